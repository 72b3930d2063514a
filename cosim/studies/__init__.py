"""cosim.studies."""
