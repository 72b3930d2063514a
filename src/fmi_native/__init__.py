"""The shared FMI 2.0 glue of the native (C) twins of the project's FMUs.

A data package: ``fmi2_glue.c`` implements every ``fmi2*`` function once for the four
native FMUs, ``mr_model.h`` is the interface a model implements, and the FMI 2.0 headers
(2-clause BSD, Modelica Association) come with it. ``cosim.build.native`` compiles them.
"""
from pathlib import Path

#: The folder with the C files.
SOURCE_DIR = Path(__file__).parent
