"""cosim.runs."""
