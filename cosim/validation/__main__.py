"""``python -m cosim.validation FMU...``: the validator's own command line (`cosim.cli.validate`)."""
import sys

from cosim.cli.validate import main

if __name__ == "__main__":
    sys.exit(main())
