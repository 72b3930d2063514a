"""Another FMU in place of a component of a system read: `replace_components`. Its one
reason to change: how a component is swapped (what of the system is kept for it).
"""
from __future__ import annotations

import dataclasses
import logging
from pathlib import Path

from cosim.engine.ssp.model import Component
from cosim.errors import UsageError

__all__ = ["replace_components"]


def replace_components(sysd, replace: dict):
    """The system with other FMUs in place of some components: ``replace`` ``{"component":
    "Other.fmu"}`` (`cosim.engine.execution.Execution` takes it). The parameter sets'
    values for a replaced component are kept where the new FMU has a parameter of that
    name and dropped (logged) where it has not; the SSD's connector declarations of a
    replaced component are dropped."""
    from fmpy import read_model_description

    names = {c.name for c in sysd.components}
    unknown = sorted(set(replace) - names)
    if unknown:
        raise UsageError(f"replace: unknown component(s) {unknown}; the system has "
                         f"{sorted(names)}")
    components, parameters_of = [], {}
    for c in sysd.components:
        if c.name in replace:
            path = Path(replace[c.name]).expanduser().absolute()
            if not path.is_file():
                raise FileNotFoundError(f"replace {c.name}: no such FMU file: {path}")
            from cosim.engine.archive import check_archive
            check_archive(path, f"replace {c.name}: {path}", kind="FMU")  # ArchiveError
            try:
                md = read_model_description(str(path))
            except Exception as exc:  # fmpy: KeyError, lxml errors, its ValidationError
                raise UsageError(f"replace {c.name}: {path} is not a usable FMU: its "
                                 f"modelDescription.xml cannot be read ({type(exc).__name__}: "
                                 f"{exc})") from None
            parameters_of[c.name] = {v.name for v in md.modelVariables
                                     if v.causality == "parameter"}
            components.append(Component(c.name, path))
        else:
            components.append(c)
    parameter_sets = {}
    for set_name, values in sysd.parameter_sets.items():
        kept = {}
        for (element, variable), value in values.items():
            if element in parameters_of and variable not in parameters_of[element]:
                logging.getLogger("cosim").info(
                    "parameter set %s: %s.%s dropped, the replacement FMU has no such "
                    "parameter", set_name, element, variable)
                continue
            kept[(element, variable)] = value
        parameter_sets[set_name] = kept
    declared = {k: v for k, v in getattr(sysd, "ssd_connectors", {}).items()
                if k not in parameters_of}
    return dataclasses.replace(sysd, components=tuple(components),
                               parameter_sets=parameter_sets, ssd_connectors=declared)
