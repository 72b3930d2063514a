"""The system of FMUs as data, read from SSP 1.0 files and checked before any FMU loads.

A system is a set of FMU components, the connections between their variables, the
system's own input connectors (the road) and named parameter sets (SSP ``.ssv`` files).
`open_system` reads it from an ``.ssp`` archive, a folder holding ``SystemStructure.ssd``
or a bare ``.ssd`` file; `check_system` compares it with the FMUs' model descriptions (no
FMU binary is loaded) and returns **every** problem at once, each located at a component
and connector, in the style of ``fmpy.validation``::

    with open_system("fmus/FullVehicle.ssp") as system:      # checked on entry
        values = parameter_set(system, "skyhook")
        ...

`check_system` holds every FMU's zip directory to the checks of `cosim.engine.archive`
before it reads its model description. Nothing here knows the vehicle: the project's own
system is defined in `cosim.car.system`.

The modules, one reason to change each:

==========  ==========================================================================
``model``   what a system is: the data classes (System, Component, Connection,
            Problem), the SSP namespaces and file names
``read``    the SSP files and what this master reads of them: `open_system`
``check``   what makes a system runnable: `check_system` and its named checks, the one
            check of parameter values, the parameter sets
``replace`` another FMU in place of a component: `replace_components`
==========  ==========================================================================

The public API (exported here): `SSD_FILE_NAME`, `FMU_TYPE`, `NAMESPACES`, `System`,
`Component`, `Connection`, `Problem`, `open_system`, `check_system`, `binary_problems`,
`parameter_problems`, `require_valid`, `parameter_set`, `replace_components`. The error is
`cosim.errors.SystemDescriptionError`.
"""
from cosim.engine.ssp.check import (binary_problems, check_system, parameter_problems,
                                    parameter_set, require_valid)
from cosim.engine.ssp.model import (FMU_TYPE, NAMESPACES, SSD_FILE_NAME, Component, Connection,
                                    Problem, System)
from cosim.engine.ssp.read import open_system
from cosim.engine.ssp.replace import replace_components

__all__ = ["SSD_FILE_NAME", "FMU_TYPE", "NAMESPACES", "System", "Component", "Connection",
           "Problem", "open_system", "check_system", "binary_problems", "parameter_problems",
           "require_valid", "parameter_set", "replace_components"]
