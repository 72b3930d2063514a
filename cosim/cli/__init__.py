"""cosim.cli."""
