"""Re-export of the shared FMI layer; the build replaces this file with a copy of it
(see cosim/build/fmi_glue/slave.py, "Vendoring")."""
from cosim.build.fmi_glue.slave import *  # noqa: F401,F403
from cosim.build.fmi_glue.slave import __all__  # noqa: F401
