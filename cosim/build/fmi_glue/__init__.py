"""The FMI glue the project's FMUs share, and the one place where it is written.

=====================  ===============================================================
``slave``              the small FMI layer of the Python slaves (pythonfmu): the variable
                       tables, the error latch, the host guards. The build copies it into
                       each Python FMU as ``<package>/_fmi.py``
``fmi2_glue.c``        every ``fmi2*`` function, once, for the four native (C) twins
``mr_model.h``         the interface a native model implements (no FMI symbol in a model)
``fmi2*.h``            the FMI 2.0 headers (2-clause BSD, Modelica Association)
=====================  ===============================================================

Vendored, not imported: a built FMU runs in someone else's host, where this package is not
installed, so each Python FMU carries its own copy of ``slave`` (``src/*_fmu/_fmi.py`` in
the source tree stands in for it by importing this module) and each native FMU carries the
C files in its ``sources/`` (FMI 2.0.4, 2.3: a source FMU is compiled by its importer).
`cosim.build.native` compiles them. This package imports nothing of ``cosim``.
"""
from pathlib import Path

#: The folder with the C files.
SOURCE_DIR = Path(__file__).parent
