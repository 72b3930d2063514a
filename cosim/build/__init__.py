"""Building the project's FMUs: the Python FMUs with pythonfmu, their native (C) twins, and
the whole car as one container FMU. It sits beside the layers: it imports the FMU
packages, the engine and the car's system files, and no study; its command lines are in
the cli (`cosim.cli.build`, `cosim.cli.export`). Every name is imported from its module.

The modules, one reason to change each:

===============  =====================================================================
``common``       what both builds share: the build record in an FMU (its hash), the
                 project version, the writing of a model description
``python_fmus``  the Python FMUs: pythonfmu, the completed modelDescription.xml,
                 RoadPlayback.fmu and its road
``native``       the native twins: mr_variables.h, their modelDescription.xml, the
                 compilers (linux64, win64)
``export``       the system of an SSP as one FMI 2.0 container FMU (fmpy)
``fmi_glue/``    the FMI glue the FMUs share, Python and C (its ``__init__`` has its
                 table); vendored into each FMU, imported by none of the above at run time
===============  =====================================================================
"""
