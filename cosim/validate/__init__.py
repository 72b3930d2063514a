"""cosim.validate."""
