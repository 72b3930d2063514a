"""cosim.build."""
