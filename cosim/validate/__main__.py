"""``python -m cosim.validate FMU...``: the validator's own command line."""
import sys

from cosim.validate.core import main

if __name__ == "__main__":
    sys.exit(main())
