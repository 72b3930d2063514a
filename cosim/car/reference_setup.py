"""The parameters of a monolithic reference run (`cosim.car.reference`): a scenario and its
overrides resolved into the physics dataclasses of the vehicle, the dampers and the
controller (`resolve_parameters`, `ReferenceSetup`).

One reason to change: how parameters reach the reference (their names, their checks).
"""
from __future__ import annotations

import numbers
from dataclasses import dataclass, field, fields
from typing import Dict, Mapping, Optional, Tuple

import numpy as np

from controller_fmu import control_laws as laws
from controller_fmu import observer as obs
from cosim.car.constants import COMPONENTS, DAMPERS
from cosim.engine.names import parameter_key
from cosim.engine.params import finite
from cosim.errors import UsageError
from damper_fmu import physics as damper
from vehicle_fmu import physics as vehicle

__all__ = ["KNOWN_VARIABLES", "ReferenceSetup", "resolve_parameters"]


_BOOLEAN = {"passive", "use_observer", "deflection_rate_from_height"}
_CONTROLLER_FIELDS = ("strategy", "alpha", "i_min", "i_max", "i_passive", "gamma",
                      "l_f", "l_r", "b_f", "b_r")
_OBSERVER_FIELDS = ("sample_period", "f_c", "f_lowpass", "body_input",
                    "deflection_rate_from_height")
_GEOMETRY = ("l_f", "l_r", "b_f", "b_r")


def _known_variables() -> Dict[str, Tuple[str, ...]]:
    out = {"vehicle": tuple(f.name for f in fields(vehicle.VehicleParams))}
    for d in DAMPERS:
        out[d] = tuple(f.name for f in fields(damper.DamperParams)) + ("passive",)
    out["controller"] = _CONTROLLER_FIELDS + _OBSERVER_FIELDS + ("use_observer",)
    return out


KNOWN_VARIABLES = _known_variables()


@dataclass(frozen=True)
class ReferenceSetup:
    """The resolved parameters of a reference run."""

    vehicle: vehicle.VehicleParams
    dampers: Tuple[damper.DamperParams, ...]  # FL, FR, RL, RR
    passive: Tuple[bool, ...]  # per corner: plain viscous damper
    controller: laws.ControllerParams
    observer: obs.ObserverParams  # its sample_period is the controller's
    use_observer: bool
    values: Dict[Tuple[str, str], object] = field(default_factory=dict)  # as given, merged

    @property
    def sample_period(self) -> float:
        return self.observer.sample_period


def _boolean(name: str, value) -> bool:
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, numbers.Integral) and value in (0, 1):
        return bool(value)
    raise UsageError(f"{name} must be a Boolean (True/False) but was {value!r}")


def resolve_parameters(scenario, parameters: Optional[Mapping] = None,
                       sample_period: Optional[float] = None,
                       system=None) -> ReferenceSetup:
    """The dataclasses of a run from a scenario and overrides.

    Parameters
    ----------
    scenario : str, mapping or None
        The name of a parameter set of ``system``: its values are those the master sets,
        read from the same ``.ssv`` and checked by the same function
        (`cosim.engine.scenarios.system_parameters`), with ``parameters`` on top; or
        ``{(component, variable): value}`` (keys also as ``"component.variable"``); None:
        no scenario (the FMUs' defaults).
    parameters : mapping, optional
        Overrides on top of the scenario, same key forms.
    sample_period : float, optional
        The controller's sample period [s]; the same as ``controller.sample_period`` (the two
        must not disagree).
    system : path, optional
        The SSP whose parameter sets a scenario name refers to (default
        :data:`cosim.car.constants.DEFAULT_SYSTEM`, ``fmus/FullVehicle.ssp``).

    Raises
    ------
    ValueError
        An unknown scenario, an unknown component or variable (all of them named), a value
        out of range (the component named, the message of the dataclass).
    """
    if scenario is None:
        base = {}
    elif isinstance(scenario, str):
        from cosim.car import constants
        from cosim.engine.scenarios import system_parameters
        base = system_parameters(constants.DEFAULT_SYSTEM if system is None else system, scenario,
                                 parameters)
    elif isinstance(scenario, Mapping):
        base = scenario
    else:
        raise UsageError(f"scenario must be a scenario name, a dict {{(component, variable): "
                         f"value}} or None but was {scenario!r}")
    values: Dict[Tuple[str, str], object] = {}
    for source in (base, parameters or {}):
        if not isinstance(source, Mapping):
            raise UsageError(f"parameters must be a dict {{(component, variable): value}} but "
                             f"was {source!r}")
        for key, value in source.items():
            if not (isinstance(key, tuple) and len(key) == 2
                    and all(isinstance(k, str) for k in key)
                    or isinstance(key, str) and "." in key):
                raise UsageError(f"parameter key must be (component, variable) or "
                                 f"'component.variable' but was {key!r}")
            values[parameter_key(key)] = value
    if sample_period is not None:
        given = values.get(("controller", "sample_period"))
        if given is not None and given != sample_period:
            raise UsageError(f"sample_period = {sample_period!r} s disagrees with the parameter "
                             f"controller.sample_period = {given!r} s")
        values[("controller", "sample_period")] = sample_period

    unknown = [f"{e}.{v}" for (e, v) in values
               if e not in KNOWN_VARIABLES or v not in KNOWN_VARIABLES[e]]
    if unknown:
        raise UsageError(
            f"unknown parameter(s) {', '.join(unknown)}; components are "
            f"{', '.join(COMPONENTS)} with the variables of VehicleParams, DamperParams "
            "(+ passive) and ControllerParams/ObserverParams (+ use_observer)")

    def of(component):
        return {v: value for (e, v), value in values.items() if e == component}

    def build(component, cls, given):
        kwargs = {}
        for name, value in given.items():
            label = f"{component}.{name}"
            if name in _BOOLEAN:
                kwargs[name] = _boolean(label, value)
            elif name in ("strategy", "body_input"):
                kwargs[name] = value  # the dataclass checks the code
            elif name == "i_passive" and value is None:
                kwargs[name] = None
            else:
                kwargs[name] = finite(label, value)
        try:
            return cls(**kwargs)
        except (TypeError, ValueError) as exc:
            raise UsageError(f"{component}: {exc}") from None

    vehicle_params = build("vehicle", vehicle.VehicleParams, of("vehicle"))
    dampers, passive = [], []
    for d in DAMPERS:
        given = of(d)
        passive.append(_boolean(f"{d}.passive", given.pop("passive", False)))
        dampers.append(build(d, damper.DamperParams, given))
    given = of("controller")
    use_observer = _boolean("controller.use_observer", given.pop("use_observer", True))
    controller = build("controller", laws.ControllerParams,
                       {k: v for k, v in given.items() if k in _CONTROLLER_FIELDS})
    observer = build("controller", obs.ObserverParams,
                     {k: v for k, v in given.items() if k in _OBSERVER_FIELDS + _GEOMETRY})
    return ReferenceSetup(vehicle=vehicle_params, dampers=tuple(dampers), passive=tuple(passive),
                          controller=controller, observer=observer, use_observer=use_observer,
                          values=values)
