"""``python -m cosim.cli``: the command line, as the console script ``mr-cosim`` runs it."""
import sys

from cosim.cli.main import console

if __name__ == "__main__":
    sys.exit(console())
