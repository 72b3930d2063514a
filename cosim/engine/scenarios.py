"""Which parameter values a run sets: a scenario (a parameter set of the system, or its
default binding, or none) with overrides on top, checked against the FMUs by the one
check (`cosim.engine.ssp.parameter_problems`). Its one reason to change: how a scenario
and overrides combine.
"""
from __future__ import annotations

from pathlib import Path
from typing import Optional

from cosim.engine.names import parameter_key
from cosim.engine.ssp import check_system, open_system, parameter_problems, parameter_set
from cosim.errors import ParameterError, SystemDescriptionError, UsageError

__all__ = ["NO_SCENARIO", "check_parameters", "scenario_values", "system_parameters"]


def check_parameters(system, variables: dict, values: dict) -> dict:
    """`cosim.engine.ssp.parameter_problems`, raising a `ParameterError` that lists every
    problem (one per line, ``parameter component.variable: ...``); returns the start
    values ``{component: {variable: value}}``."""
    start, problems = parameter_problems(system, variables, values)
    if problems:  # "c.v must be ... but was ...", or "parameter c.v: unknown ..."
        raise ParameterError("\n".join(
            f"{p.element}.{p.connector} {p.message}" if p.message.startswith("must be ")
            else f"parameter {p}" for p in problems))
    return start


#: ``scenario`` that applies no parameter set, not even the SSD's default binding
NO_SCENARIO = "none"


def scenario_values(system, scenario: Optional[str]):
    """``(name of the set applied or None, its values)``: ``scenario`` None is the SSD's
    default binding (system-level, else the components' inline bindings, as libcosim
    applies them), :data:`NO_SCENARIO` ("none") no set at all, any other name that set
    (a `UsageError` lists the known ones)."""
    if scenario is not None and not isinstance(scenario, str):
        raise UsageError(f"scenario must be the name of a parameter set or None but was "
                         f"{scenario!r} ({type(scenario).__name__})")
    if scenario == NO_SCENARIO:
        return None, {}
    name = system.default_parameter_set if scenario is None else scenario
    if name is None:
        return None, {}
    return name, dict(parameter_set(system, name))


def system_parameters(system, scenario: Optional[str] = None,
                      parameters: Optional[dict] = None) -> dict:
    """The parameter values a run of ``system`` sets: parameter set ``scenario``
    (`scenario_values`: None the SSD's default, "none" none) with ``parameters`` on top,
    checked against the FMUs (`check_parameters`), as ``{(component, variable): value as
    the FMU takes it}``."""
    read = {}
    with open_system(system, check=False) as sysd:
        problems = check_system(sysd, model_descriptions=read)
        if problems:
            raise SystemDescriptionError(str(system), problems)
        variables = {c.name: {v.name: v for v in read[Path(c.fmu)].modelVariables}
                     for c in sysd.components}
        values = scenario_values(sysd, scenario)[1]
        for key, value in (parameters or {}).items():
            values[parameter_key(key)] = value
        start = check_parameters(sysd, variables, values)
    return {(c, v): value for c, given in start.items() for v, value in given.items()}
