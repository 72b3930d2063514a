"""cosim.engine."""
