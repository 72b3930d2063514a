"""cosim.car."""
