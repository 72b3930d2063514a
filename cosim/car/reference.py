"""Monolithic reference: the coupled vehicle, dampers and controller in one process.

A second code path to the co-simulation: the same system as the three FMUs, but
without FMI and without the plant's zero-order-hold stepping. The continuous part is
integrated with ``scipy.integrate.solve_ivp``; only the controller is discrete, as in its
FMU. Entry point: :func:`simulate_reference`.

Continuous part (state ``s = [x, I]``, 14 + 4)
----------------------------------------------
- ``x`` the 14 plant states, ``x' = A x + B u`` with ``(A, B) = state_space(VehicleParams)``
  (eqs. 1-5), ``u = [z_r (4), F (4)]``;
- ``I`` the effective coil currents of the four damper lags,
  ``tau I' = clamp(I_cmd, 0, i_max) - I``; a corner with ``tau = 0`` has no lag and its
  effective current is the clamped command itself (its entry of ``I`` is carried, unused);
- the road ``z_r(t)``: linear interpolation of the :class:`~cosim.car.road.RoadProfile` columns
  FL, FR, RL, RR, continuous in time (an interval is cut at the profile's knots inside it, so
  the right-hand side is smooth on every piece solve_ivp integrates);
- the damper forces, from the state at every right-hand-side evaluation: eq. (11),
  ``F = alpha(I) tanh(beta v + delta sign(x)) + c(I) v + k x + f0`` with ``x, v = G x`` the
  deflection and its rate (:func:`mr_force_array` is ``damper_fmu.physics.mr_force`` on
  arrays), or ``F = passive_damping v`` in passive mode.

The term ``delta sign(x)`` and sticking
---------------------------------------
Eq. (11) jumps by ``2 alpha(I) tanh(delta)`` (up to 263 N at 1 A) when the deflection
changes sign, and the jump always pushes the deflection back towards 0. Where the other
forces across a suspension are smaller than ``alpha(I) tanh(delta)`` -- at rest, at the start
of every run, and at the rear wheels of a "delayed" road until the road reaches them -- the
exact solution chatters about ``x = 0`` ever faster (a plain solve_ivp needed 10^5
right-hand-side calls per millisecond there). Its limit (Filippov) is a locked suspension.
The reference integrates that limit:

- a *free* corner is integrated with ``sign(x)`` fixed to the side it is on (``mode.side``),
  which is eq. (11) exactly while ``x`` keeps its sign; a zero crossing inside a piece is
  detected (end values and a cubic Hermite bound on the piece), located on solve_ivp's dense
  output (brentq) and the integration restarts there on the other side;
- a crossing slower than :data:`STICK_SPEED` (1e-4 m/s) where the damper can hold the
  corner *sticks* it: ``x = v = 0`` (a plastic impact removes the residual rate, below
  0.02 N*s), the damper force is the constraint force that keeps ``v' = 0``; at ``t = 0``
  every MR corner starts stuck (the car is at rest);
- a stuck corner is released, on the side the force pushes it, when its constraint force
  leaves the band ``f0 +- alpha(I) tanh(delta)`` that eq. (11) spans at ``x = v = 0``.

Passive dampers and a damper with ``delta = 0`` or ``alpha = 0`` never stick. The time each
corner was stuck is in ``ReferenceResult.stuck_time`` (on the class D road at 40 km/h with
delayed rear tracks, seed 1: 1 to 4 ms front, 60 to 100 ms rear, all at the start).

Discrete part: the controller
-----------------------------
It samples at ``t_k = k * sample_period`` (k = 0 .. N, ``N * sample_period = duration``) and
holds its command over ``[t_k, t_k+1)``, as the controller FMU does. At ``t_k`` it reads the
plant at that instant: the ideal signals ``theta, phi, v_s_c, v_us_c, defl_rate_c`` and the
measured ones ``a_g, alpha_theta, alpha_phi, a_s_c, a_us_c, defl_c``, the accelerations being
the true ones, from the state *and* the damper forces at ``t_k`` (with the current in effect
just before the sample). With ``use_observer`` it runs ``StateObserver.step`` on the measured
signals; then ``control_laws.command_currents``. So the run goes sample interval by sample
interval: controller sample at ``t_k``, solve_ivp from ``t_k`` to ``t_k+1``, sample at
``t_k+1``, ...

Start: the plant at rest in static equilibrium (``x = 0``), the observer at rest, the lags
at the clamped command of the first sample (no transient, as the damper FMU intends with
"start at the commanded current").

Recorded values
---------------
``ReferenceResult.series`` holds, at every sample instant, the values of the continuous
state at that instant and the accelerations and forces from it, with the command issued at
that instant (the right limit; it differs from the left limit only for a corner without lag,
``tau = 0``, whose current jumps at the sample). The force of a stuck corner is its
constraint force. ``damper_c.I_eff`` is 0 in passive mode, as the damper FMU reports. Names
are those of the co-simulation master (``vehicle.a_g``, ``damper_FL.F``,
``controller.I_cmd_FL``, ``road_FL``, ...; :data:`DEFAULT_RECORD`, :data:`RECORDABLE`);
``metrics`` is ``cosim.car.metrics.metrics_from_series`` over every sample, whatever is recorded.

Accuracy and speed
------------------
On 20 s of class D road the metrics move by less than 0.05 % between rtol 1e-7 (default),
rtol 1e-9 and DOP853. ``mr-cosim bench`` measures the time of a 20 s run at 1 ms.
"""
from __future__ import annotations

import math
import numbers
import time as _time
from dataclasses import dataclass, field, fields
from typing import Dict, Mapping, Optional, Sequence, Tuple

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from controller_fmu import control_laws as laws
from controller_fmu import observer as obs
from cosim.car.experiment import COMPONENTS, CORNERS, DAMPERS, DEFAULT_RECORD
from cosim.errors import UsageError
from cosim.car.metrics import METRICS, metrics_from_series
from cosim.engine.names import parameter_key
from cosim.engine.params import positive
from cosim.car.road import RoadProfile
from damper_fmu import physics as damper
from vehicle_fmu import physics as vehicle

__all__ = [
    "CORNERS",
    "DEFAULT_RECORD",
    "KNOWN_VARIABLES",
    "RECORDABLE",
    "STICK_SPEED",
    "ReferenceSetup",
    "ReferenceResult",
    "mr_force_array",
    "resolve_parameters",
    "simulate_reference",
]

#: The wall time of a 20 s run at the 1 ms sample period (RK45, rtol 1e-7) is what
#: ``mr-cosim bench`` reports as ``reference_s``; 140 000 right-hand-side calls (passive)
#: and 152 000 calls plus ~600 crossing/stick events (skyhook, combined): about 0.2 ms of
#: Python per 1 ms sample interval, most of it solve_ivp's own per-call overhead and the 7
#: calls of one RK45 step.


# ------------------------------------------------------------------------- the damper force


def mr_force_array(x, v, current, p) -> np.ndarray:
    """Eq. (11) on arrays: ``damper_fmu.physics.mr_force`` vectorised with numpy.

    ``F = (alpha_0 + alpha_1 I) tanh(beta v + delta sign(x)) + (c_0 + c_1 I) v + k x + f0``
    with ``sign(0) = 0`` (as ``mr_force``).

    Parameters
    ----------
    x, v, current : array_like
        Deflection [m] (positive in extension), its rate [m/s], effective current [A];
        broadcast together.
    p : DamperParams, or an object with array attributes of the same names
        The coefficients; arrays broadcast with ``x`` (one entry per corner, say).

    Returns
    -------
    numpy.ndarray
        The force [N], positive in extension.
    """
    x = np.asarray(x, dtype=float)
    v = np.asarray(v, dtype=float)
    current = np.asarray(current, dtype=float)
    alpha = p.alpha_0 + p.alpha_1 * current
    c = p.c_0 + p.c_1 * current
    return alpha * np.tanh(p.beta * v + p.delta * np.sign(x)) + c * v + p.stiffness * x \
        + p.bias_force


@dataclass(frozen=True)
class _DamperArrays:
    """The four corners' coefficients as arrays (FL, FR, RL, RR), for mr_force_array."""

    alpha_0: np.ndarray
    alpha_1: np.ndarray
    c_0: np.ndarray
    c_1: np.ndarray
    beta: np.ndarray
    delta: np.ndarray
    stiffness: np.ndarray
    bias_force: np.ndarray
    i_max: np.ndarray
    time_constant: np.ndarray
    passive_damping: np.ndarray

    @classmethod
    def of(cls, dampers: Sequence[damper.DamperParams]) -> "_DamperArrays":
        return cls(**{f.name: np.array([getattr(d, f.name) for d in dampers], dtype=float)
                      for f in fields(cls)})


# ------------------------------------------------------------------------- the parameters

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


def _real(name: str, value) -> float:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Real):
        raise UsageError(f"{name} must be a real number but was {value!r}")
    return float(value)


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
        :data:`cosim.car.experiment.DEFAULT_SYSTEM`, ``fmus/FullVehicle.ssp``).

    Raises
    ------
    ValueError
        An unknown scenario, an unknown component or variable (all of them named), a value
        out of range (the component named, the message of the dataclass).
    """
    if scenario is None:
        base = {}
    elif isinstance(scenario, str):
        from cosim.car import experiment as car
        from cosim.engine.scenarios import system_parameters
        base = system_parameters(car.DEFAULT_SYSTEM if system is None else system, scenario,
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
                kwargs[name] = _real(label, value)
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


# ------------------------------------------------------------------------- the result


@dataclass
class ReferenceResult:
    """A reference run: sample instants, recorded series, metrics."""

    time: np.ndarray  # sample instants 0, T, ..., duration [s]
    series: Dict[str, np.ndarray]  # "vehicle.a_g" -> values at `time`
    metrics: Dict[str, float]  # cosim.car.metrics.metrics_from_series over every sample
    setup: ReferenceSetup
    wall_time_s: float = 0.0
    n_rhs: int = 0  # right-hand-side evaluations
    n_events: int = 0  # stick, release and zero-crossing events of the deflections
    stuck_time: Dict[str, float] = field(default_factory=dict)  # per corner, time stuck [s]

    def data(self) -> Dict[str, np.ndarray]:
        """``{"time": ..., **series}``, like ``cosim.engine.results.RunResult.data()``."""
        return {"time": self.time, **self.series}


# ------------------------------------------------------------------------- the simulation

_OUT = {name: i for i, name in enumerate(vehicle.OUTPUT_NAMES)}

#: A deflection zero crossing slower than this [m/s], at a corner whose damper can hold it
#: (the constraint force within the yield band), ends the bounces and starts a stick phase.
STICK_SPEED = 1e-4
_X_TOL = 1e-12  # [m] a dip of the deflection across zero shallower than this is no crossing
_GRID = 33  # points of the dense output searched for the first event of a piece
_MAX_EVENTS = 10_000  # per sample interval; more means a Zeno-like run the reference cannot do


def _idx(kind: str) -> list:
    return [_OUT[f"{kind}_{c}"] for c in CORNERS]


@dataclass
class _Segment:
    """What is held on one piece of integration: the road line and the command."""

    ta: float  # start of the piece [s]
    r0: np.ndarray  # road at ta [m]
    slope: np.ndarray  # road slope [m/s]
    i_cl: np.ndarray  # clamped command [A]
    c0: np.ndarray  # constant part of the state derivative at ta
    c1: np.ndarray  # its rate (road slope through the tyres)


@dataclass
class _Mode:
    """The discrete state of the corners: which stick, and the sign of the others' deflection."""

    side: np.ndarray  # +1 / -1: sign(defl) of a free corner on this piece
    stuck: np.ndarray  # bool: deflection and its rate held at 0 by the damper


class _System:
    """The continuous part: matrices, the mode-fixed right-hand side, forces and outputs."""

    def __init__(self, setup: ReferenceSetup):
        A, B = vehicle.state_space(setup.vehicle)
        self.Cy, self.Dy = vehicle.output_matrices(setup.vehicle)
        M, _, _, _, Gq = vehicle.system_matrices(setup.vehicle)
        n = vehicle.N_STATE
        self.n, self.N = n, n + 4
        p = _DamperArrays.of(setup.dampers)
        self.p = p
        self.pc = _DamperArrays(**{f.name: getattr(p, f.name)[:, None] for f in fields(p)})
        self.passive = np.array(setup.passive, dtype=bool)
        self.lagged = p.time_constant > 0.0
        self.inv_tau = np.where(self.lagged, 1.0 / np.where(self.lagged, p.time_constant, 1.0),
                                0.0)
        N = self.N
        self.Aa = np.zeros((N, N))
        self.Aa[:n, :n] = A
        self.Aa[n:, n:] = -np.diag(self.inv_tau)
        self.Bra = np.zeros((N, 4))
        self.Bra[:n] = B[:, :4]
        self.Bfa = np.zeros((N, 4))
        self.Bfa[:n] = B[:, 4:]
        self.Gd = np.zeros((4, N))
        self.Gd[:, :n] = self.Cy[_idx("defl")]
        self.Gv = np.zeros((4, N))
        self.Gv[:, :n] = self.Cy[_idx("defl_rate")]
        self.G8 = np.vstack([self.Gd, self.Gv])
        self.GA = np.vstack([self.G8, self.Aa])  # one product gives defl, rate and A s
        self.Cfull = np.hstack([self.Cy, self.Dy])  # outputs from [x, road, force]
        self.H = self.Gv @ self.Bfa  # d(defl rate)/dt per newton of damper force, -G M^-1 G^T
        self.Gq = Gq
        self.minv = 1.0 / np.diag(M)
        # corners whose force jumps with sign(defl), i.e. that can stick
        self.relay = ~self.passive & (p.delta > 0.0) & ((p.alpha_0 > 0.0) | (p.alpha_1 > 0.0))
        self.tanh_delta = np.tanh(p.delta)
        self._stuck_cache: dict = {}
        self.n_rhs = 0

    # --- pieces ------------------------------------------------------------------------
    def clamp(self, i_cmd) -> np.ndarray:
        return np.minimum(np.maximum(np.asarray(i_cmd, dtype=float), 0.0), self.p.i_max)

    def segment(self, ta: float, r0: np.ndarray, slope: np.ndarray, i_cl: np.ndarray):
        c0 = self.Bra @ r0
        c0[self.n:] += self.inv_tau * i_cl
        return _Segment(ta, r0, slope, i_cl, c0, self.Bra @ slope)

    def _stuck_matrices(self, stuck: np.ndarray):
        key = tuple(bool(b) for b in stuck)
        got = self._stuck_cache.get(key)
        if got is None:
            idx = np.flatnonzero(stuck)
            winv = np.linalg.inv(self.H[np.ix_(idx, idx)])
            got = (idx, -winv @ self.Gv[idx], self.Bfa[:, idx])
            self._stuck_cache[key] = got
        return got

    # --- the right-hand side -------------------------------------------------------------
    def evaluate(self, t, s, mode: _Mode, seg: _Segment):
        """State derivative, damper forces and effective currents at ``(t, s)``.

        ``s`` is one state (N,) or states (N, m) at times ``t`` (m,). A free corner's force is
        eq. (11) with ``sign(defl)`` = ``mode.side`` (equal to the exact model while the
        deflection keeps its sign); a stuck corner's force is the constraint force that keeps
        its deflection rate at 0.
        """
        s2 = s[:, None] if s.ndim == 1 else s
        pc, n = self.pc, self.n
        dv = self.G8 @ s2
        d, v = dv[:4], dv[4:]
        cur = np.where(self.lagged[:, None], s2[n:], seg.i_cl[:, None])
        z = pc.beta * v + pc.delta * mode.side[:, None]
        f = (pc.alpha_0 + pc.alpha_1 * cur) * np.tanh(z) + (pc.c_0 + pc.c_1 * cur) * v \
            + pc.stiffness * d + pc.bias_force
        f = np.where(self.passive[:, None], pc.passive_damping * v, f)
        ds = self.Aa @ s2 + seg.c0[:, None] + seg.c1[:, None] * (np.asarray(t) - seg.ta)
        if mode.stuck.any():
            idx, lam_map, bfs = self._stuck_matrices(mode.stuck)
            f[idx] = 0.0
            ds += self.Bfa @ f
            lam = lam_map @ ds  # keeps G_v ds = 0 on the stuck corners
            ds += bfs @ lam
            f[idx] = lam
        else:
            ds += self.Bfa @ f
        if s.ndim == 1:
            return ds[:, 0], f[:, 0], cur[:, 0]
        return ds, f, cur

    def rhs(self, mode: _Mode, seg: _Segment):
        """``fun(t, s)`` for solve_ivp on one piece: :meth:`evaluate` for one state, written
        out with the mode and the segment folded into constants (the hot loop)."""
        p, n = self.p, self.n
        Bfa, GA = self.Bfa, self.GA
        c0 = seg.c0 - seg.ta * seg.c1
        c1 = seg.c1
        lagged = self.lagged
        all_lagged = bool(lagged.all())
        i_cl = seg.i_cl
        a0, a1, c_0, c_1 = p.alpha_0, p.alpha_1, p.c_0, p.c_1
        beta, kd, f0 = p.beta, p.stiffness, p.bias_force
        spring = bool(np.any(kd != 0.0) or np.any(f0 != 0.0))
        dside = p.delta * mode.side
        passive = self.passive
        any_passive, all_passive = bool(passive.any()), bool(passive.all())
        pd = p.passive_damping
        stuck = mode.stuck
        if stuck.any():
            idx, lam_map, bfs = self._stuck_matrices(stuck)
        else:
            idx = None

        def fun(t, s):
            self.n_rhs += 1
            both = GA @ s
            d, v, ds = both[:4], both[4:8], both[8:]
            if all_passive:
                f = pd * v
            else:
                cur = s[n:] if all_lagged else np.where(lagged, s[n:], i_cl)
                f = (a0 + a1 * cur) * np.tanh(beta * v + dside) + (c_0 + c_1 * cur) * v
                if spring:
                    f += kd * d + f0
                if any_passive:
                    f = np.where(passive, pd * v, f)
            if idx is not None:
                f[idx] = 0.0
                ds += c0 + c1 * t + Bfa @ f
                ds += bfs @ (lam_map @ ds)
                return ds
            ds += c0 + c1 * t + Bfa @ f
            return ds

        return fun

    def margins(self, f, cur):
        """How far stuck forces are inside the yield band: (upper, lower) margins [N]."""
        pc = self.pc if np.ndim(f) == 2 else self.p
        band = (pc.alpha_0 + pc.alpha_1 * cur) * (self.tanh_delta[:, None] if np.ndim(f) == 2
                                                  else self.tanh_delta)
        return band - (f - pc.bias_force), band + (f - pc.bias_force)

    def project(self, s: np.ndarray, stuck: np.ndarray) -> np.ndarray:
        """Set the stuck corners' deflection and rate to 0 with the least mass-weighted change
        (a plastic impact on the rates)."""
        if not stuck.any():
            return s
        n7 = vehicle.N_DOF
        g = self.Gq[stuck]
        mg = self.minv[:, None] * g.T  # M^-1 G^T
        k = g @ mg
        out = s.copy()
        out[:n7] -= mg @ np.linalg.solve(k, g @ s[:n7])
        out[n7:2 * n7] -= mg @ np.linalg.solve(k, g @ s[n7:2 * n7])
        return out

    def outputs(self, s: np.ndarray, road: np.ndarray, force: np.ndarray) -> np.ndarray:
        return self.Cfull @ np.concatenate((s[:self.n], road, force))


def _hermite_dips(xa, va, xb, vb, h, side) -> np.ndarray:
    """Whether ``side * defl`` dips below -_X_TOL on a piece of length h, from the cubic Hermite
    interpolant of the end values (catches a crossing and return inside one piece)."""
    u, du, w, dw = side * xa, side * va * h, side * xb, side * vb * h
    a = 2 * u + du - 2 * w + dw
    b = -3 * u - 2 * du + 3 * w - dw
    c = du
    low = np.minimum(u, w)
    # critical points of a s^3 + b s^2 + c s + u in (0, 1)
    disc = b * b - 3 * a * c
    ok = disc >= 0
    root = np.sqrt(np.where(ok, disc, 0.0))
    for sgn in (1.0, -1.0):
        with np.errstate(divide="ignore", invalid="ignore"):
            sc = np.where(np.abs(a) > 1e-300, (-b + sgn * root) / (3 * a),
                          np.where(np.abs(b) > 1e-300, -c / (2 * b), 0.0))
        inside = ok & (sc > 0) & (sc < 1)
        val = ((a * sc + b) * sc + c) * sc + u
        low = np.where(inside, np.minimum(low, val), low)
    return low < -_X_TOL


class _Run:
    """One reference run: the mode logic around solve_ivp."""

    def __init__(self, system: _System, method: str, rtol: float, atol: float):
        self.sys, self.method, self.rtol, self.atol = system, method, rtol, atol
        self.n_events = 0
        self.n_stick = 0

    def solve(self, t, tb, s, mode, seg, dense=False):
        sol = solve_ivp(self.sys.rhs(mode, seg), (t, tb), s, method=self.method,
                        rtol=self.rtol, atol=self.atol, first_step=tb - t, dense_output=dense)
        if not sol.success:
            raise RuntimeError(f"solve_ivp failed on [{t}, {tb}] s: {sol.message}")
        return sol

    def _suspect(self, t, tb, sa, sb, mode, seg) -> bool:
        sys = self.sys
        if mode.stuck.any():
            _, f, cur = sys.evaluate(tb, sb, mode, seg)
            hi, lo = sys.margins(f, cur)
            tol = 1e-9 * (1.0 + np.abs(f))
            if np.any(mode.stuck & ((hi < -tol) | (lo < -tol))):
                return True
        free = sys.relay & ~mode.stuck
        if free.any():
            dva, dvb = sys.G8 @ sa, sys.G8 @ sb
            xa, va, xb, vb = dva[:4], dva[4:], dvb[:4], dvb[4:]
            h, side = tb - t, mode.side
            # the cubic Hermite interpolant is >= min(ends) - 4/27 (|x'(a)| + |x'(b)|) h
            low = np.minimum(side * xa, side * xb) - (4.0 / 27.0) * h * (np.abs(va) + np.abs(vb))
            if np.any(free & (low < -_X_TOL)):
                dips = _hermite_dips(xa, va, xb, vb, h, side)
                if np.any(free & dips):
                    return True
        return False

    def _locate(self, t, tb, sol, mode, seg):
        """The first event on the piece: (time, corner, kind) or None."""
        sys = self.sys
        ts = np.linspace(t, tb, _GRID)
        states = sol.sol(ts)
        candidates = []
        free = sys.relay & ~mode.stuck
        if free.any():
            g = mode.side[:, None] * (sys.Gd @ states)
            for i in np.flatnonzero(free):
                candidates.append((i, "cross", g[i], _X_TOL))
        if mode.stuck.any():
            _, f, cur = sys.evaluate(ts, states, mode, seg)
            hi, lo = sys.margins(f, cur)
            tol = 1e-9 * (1.0 + np.abs(f).max(axis=1))
            for i in np.flatnonzero(mode.stuck):
                candidates.append((i, "release_hi", hi[i], tol[i]))
                candidates.append((i, "release_lo", lo[i], tol[i]))
        best = None
        for i, kind, g, tol in candidates:
            below = np.flatnonzero(g[1:] < -tol)
            if below.size == 0:
                continue
            j = int(below[0]) + 1
            if g[j - 1] >= 0.0:
                te = brentq(lambda tt: self._g(tt, sol, mode, seg, i, kind), ts[j - 1], ts[j],
                            xtol=1e-15, rtol=8.9e-16)
            else:
                te = float(ts[j - 1])
            if best is None or te < best[0]:
                best = (te, i, kind)
        return best

    def _g(self, tt, sol, mode, seg, i, kind):
        sys = self.sys
        s = sol.sol(tt)
        if kind == "cross":
            return float(mode.side[i] * (sys.Gd[i] @ s))
        _, f, cur = sys.evaluate(tt, s, mode, seg)
        hi, lo = sys.margins(f, cur)
        return float(hi[i] if kind == "release_hi" else lo[i])

    def try_stick(self, t, s, mode, seg, corners) -> Optional[np.ndarray]:
        """Stick ``corners`` (a bool mask) if the damper can hold every stuck corner; returns
        the projected state or None."""
        trial = _Mode(mode.side.copy(), mode.stuck | corners)
        sp = self.sys.project(s, trial.stuck)
        _, f, cur = self.sys.evaluate(t, sp, trial, seg)
        hi, lo = self.sys.margins(f, cur)
        if np.all(~trial.stuck | ((hi >= 0.0) & (lo >= 0.0))):
            self.n_stick += int(np.count_nonzero(corners & ~mode.stuck))
            mode.stuck[:] = trial.stuck
            return sp
        return None

    def release(self, t, s, mode, seg) -> None:
        """Free the stuck corners whose constraint force has left the yield band, worst first."""
        while mode.stuck.any():
            _, f, cur = self.sys.evaluate(t, s, mode, seg)
            hi, lo = self.sys.margins(f, cur)
            worst = np.where(mode.stuck, np.minimum(hi, lo), np.inf)
            i = int(np.argmin(worst))
            if worst[i] >= 0.0:
                return
            mode.stuck[i] = False
            mode.side[i] = 1.0 if hi[i] < lo[i] else -1.0  # pulled into extension: defl > 0

    def transition(self, t, s, mode, seg, i, kind) -> np.ndarray:
        self.n_events += 1
        if kind == "cross":
            v = float(self.sys.Gv[i] @ s)
            mask = np.zeros(4, dtype=bool)
            mask[i] = True
            stuck = self.try_stick(t, s, mode, seg, mask) if abs(v) <= STICK_SPEED else None
            if stuck is not None:
                s = stuck
            else:
                mode.side[i] = math.copysign(1.0, v) if v != 0.0 else -mode.side[i]
        else:
            mode.stuck[i] = False
            mode.side[i] = 1.0 if kind == "release_hi" else -1.0
        self.release(t, s, mode, seg)
        return s

    def advance(self, ta, tb, s, mode, seg) -> np.ndarray:
        """Integrate one piece [ta, tb], switching modes at the events inside it."""
        t, events = ta, 0
        while tb - t > 1e-12 * (tb - ta):
            sol = self.solve(t, tb, s, mode, seg)
            sb = sol.y[:, -1].copy()
            if not self._suspect(t, tb, s, sb, mode, seg):
                return sb
            sol = self.solve(t, tb, s, mode, seg, dense=True)
            hit = self._locate(t, tb, sol, mode, seg)
            if hit is None:
                return sb
            te, i, kind = hit
            s = sol.sol(te)
            t = te
            s = self.transition(t, s, mode, seg, i, kind)
            events += 1
            if events > _MAX_EVENTS:
                raise RuntimeError(
                    f"more than {_MAX_EVENTS} stick/slip events between {ta} s and {tb} s: the "
                    "deflection chatters about 0 faster than the reference can follow")
        return s


@dataclass
class _Plan:
    road: np.ndarray  # (m, 4) road at the sample instants [m]
    slope: np.ndarray  # (m - 1, 4) slope on each interval's first piece [m/s]
    single: np.ndarray  # (m - 1,) the interval is one piece


class _Road:
    """Linear interpolation of a RoadProfile, piece by piece between its knots."""

    def __init__(self, road: Optional[RoadProfile]):
        if road is None:
            self.time = np.array([0.0, math.inf])
            self.tracks = np.zeros((2, 4))
            self.slopes = np.zeros((1, 4))
        else:
            self.time = np.asarray(road.time, dtype=float)
            self.tracks = np.asarray(road.tracks, dtype=float)
            self.slopes = np.diff(self.tracks, axis=0) / np.diff(self.time)[:, None]

    def segment(self, t: float) -> int:
        j = int(np.searchsorted(self.time, t, side="right")) - 1
        return min(max(j, 0), self.time.size - 2)

    def line(self, t: float):
        """(value at t, slope) of the segment holding t."""
        j = self.segment(t)
        return self.tracks[j] + (t - self.time[j]) * self.slopes[j], self.slopes[j]

    def plan(self, times: np.ndarray):
        """For sample instants ``times``: the road there, each interval's slope and whether
        the interval lies inside one segment (no knot strictly inside)."""
        eps = 1e-9 * np.diff(times)
        lo = np.searchsorted(self.time, times[:-1] + eps, side="right")
        hi = np.searchsorted(self.time, times[1:] - eps, side="left")
        mid = 0.5 * (times[:-1] + times[1:])
        j = np.clip(np.searchsorted(self.time, mid, side="right") - 1, 0, self.time.size - 2)
        jt = np.clip(np.searchsorted(self.time, times, side="right") - 1, 0, self.time.size - 2)
        road = self.tracks[jt] + (times - self.time[jt])[:, None] * self.slopes[jt]
        single = hi <= lo
        # on a one-segment interval the line through the interval's start
        road_start = self.tracks[j] + (times[:-1] - self.time[j])[:, None] * self.slopes[j]
        road[:-1] = np.where(single[:, None], road_start, road[:-1])
        return _Plan(road=road, slope=self.slopes[j], single=single)

    def pieces(self, ta: float, tb: float):
        """``[(start, end, value at start, slope)]`` covering ``[ta, tb]``, cut at the knots
        strictly inside (knots within 1e-9 of the interval from an end are not cuts)."""
        eps = 1e-9 * (tb - ta)
        lo = int(np.searchsorted(self.time, ta + eps, side="right"))
        hi = int(np.searchsorted(self.time, tb - eps, side="left"))
        cuts = [ta] + [float(t) for t in self.time[lo:hi]] + [tb]
        out = []
        for a, b in zip(cuts[:-1], cuts[1:]):
            j = self.segment(0.5 * (a + b))
            out.append((a, b, self.tracks[j] + (a - self.time[j]) * self.slopes[j],
                        self.slopes[j]))
        return out


def _record_names() -> Tuple[str, ...]:
    names = tuple(f"road_{c}" for c in CORNERS)
    names += tuple(f"vehicle.{n}" for n in vehicle.OUTPUT_NAMES)
    names += tuple(f"damper_{c}.{k}" for c in CORNERS for k in ("F", "I_eff"))
    names += tuple(f"controller.{k}_{c}" for k in ("I_cmd", "I_vertical", "I_attitude",
                                                   "defl_rate_used") for c in CORNERS)
    names += ("controller.theta_used", "controller.phi_used")
    names += tuple(f"reference.stuck_{c}" for c in CORNERS)
    return names


#: Every name ``record`` accepts.
RECORDABLE = _record_names()


def simulate_reference(scenario, road: Optional[RoadProfile], duration: float,
                       sample_period: Optional[float] = None,
                       parameters: Optional[Mapping] = None, rtol: float = 1e-7,
                       atol: float = 1e-9, record: Optional[Sequence[str]] = None,
                       method: str = "RK45", system=None) -> ReferenceResult:
    """Integrate the coupled system monolithically (see the module docstring).

    Parameters
    ----------
    scenario : str, mapping or None
        A parameter set of ``system`` (the values the master sets: `resolve_parameters`) or
        ``{(component, variable): value}`` (keys also ``"component.variable"``); None: the
        FMUs' defaults.
    road : RoadProfile or None
        Must cover ``[0, duration]``; None is a flat road.
    duration : float
        Simulated time [s], > 0, a whole number of sample periods.
    sample_period : float, optional
        The controller's sample period [s]; default ``controller.sample_period`` of the
        parameters, else 0.001 s.
    parameters : mapping, optional
        Overrides on top of the scenario.
    rtol, atol : float
        Tolerances of solve_ivp, > 0.
    record : sequence of str, optional
        Names kept in ``series`` (default :data:`DEFAULT_RECORD`, any of :data:`RECORDABLE`).
        The metrics are computed whatever is recorded.
    method : str
        solve_ivp's explicit Runge-Kutta method: "RK45" (default), "DOP853" or "RK23".
    system : path
        The SSP a scenario name refers to (default ``fmus/FullVehicle.ssp``).

    Returns
    -------
    ReferenceResult

    Raises
    ------
    ValueError
        A bad argument or parameter, named with the allowed range and the value.
    """
    started = _time.perf_counter()
    duration = positive("duration", duration, "s")
    if sample_period is not None:
        sample_period = positive("sample_period", sample_period, "s")
    rtol = positive("rtol", rtol, "")
    atol = positive("atol", atol, "")
    if method not in ("RK45", "DOP853", "RK23"):
        raise UsageError(f"method must be 'RK45', 'DOP853' or 'RK23' but was {method!r}")
    setup = resolve_parameters(scenario, parameters, sample_period, system)
    period = setup.sample_period
    n_samples = round(duration / period)
    if n_samples < 1 or abs(n_samples * period - duration) > 1e-9 * max(1.0, duration):
        raise UsageError(f"duration must be a whole number of sample periods of {period} s but "
                         f"was {duration} s")
    if road is not None:
        if not isinstance(road, RoadProfile):
            raise UsageError(f"road must be a cosim.car.road.RoadProfile or None but was a "
                             f"{type(road).__name__}")
        if road.time[-1] < duration - 1e-9 * max(1.0, duration):
            raise UsageError(f"the road covers [{road.time[0]}, {road.time[-1]}] s but the run "
                             f"needs [0, {duration}] s")
    record = tuple(DEFAULT_RECORD if record is None else record)
    unknown = [r for r in record if r not in RECORDABLE]
    if unknown:
        raise UsageError(f"cannot record {', '.join(map(repr, unknown))}; the reference records "
                         "road_<c>, vehicle.<plant output>, damper_<c>.F, damper_<c>.I_eff, "
                         "controller.I_cmd_<c>, I_vertical_<c>, I_attitude_<c>, "
                         "defl_rate_used_<c>, theta_used, phi_used, reference.stuck_<c>")

    system = _System(setup)
    run = _Run(system, method, rtol, atol)
    rd = _Road(road)
    n = system.n
    cp, strategy = setup.controller, setup.controller.strategy
    observer = obs.StateObserver(setup.observer) if setup.use_observer else None
    corners_input = setup.observer.body_input == obs.BodyAccelerationInput.CORNERS
    i_body = ([_OUT[f"a_s_{c}"] for c in CORNERS] if corners_input
              else [_OUT["a_g"], _OUT["alpha_theta"], _OUT["alpha_phi"]])
    i_wheel, i_defl = _idx("a_us"), _idx("defl")
    i_vs, i_vus, i_rate = _idx("v_s"), _idx("v_us"), _idx("defl_rate")
    i_theta, i_phi = _OUT["theta"], _OUT["phi"]

    m = n_samples + 1
    times = np.arange(m, dtype=float) * period
    Y = np.empty((m, len(vehicle.OUTPUT_NAMES)))
    R = np.empty((m, 4))
    Fs = np.empty((m, 4))
    Ie = np.empty((m, 4))
    stuck_rec = np.empty((m, 4))
    ctrl = {k: np.empty((m, 4)) for k in ("I_cmd", "I_vertical", "I_attitude", "defl_rate_used")}
    theta_used, phi_used = np.empty(m), np.empty(m)

    s = np.zeros(system.N)
    i_cl = system.clamp(np.zeros(4))  # before the first sample
    # at rest: every corner that can stick does, unless its damper cannot hold it
    mode = _Mode(side=np.ones(4), stuck=system.relay.copy())
    r, slope = rd.line(0.0)
    run.release(0.0, s, mode, system.segment(0.0, r, slope, i_cl))
    plan = rd.plan(times)
    # the right limit equals the left one unless a corner's current jumps at the sample
    jumps = bool(np.any(~system.lagged & ~system.passive))
    last_seg = system.segment(0.0, plan.road[0], plan.slope[0], i_cl)
    for k in range(m):
        t = float(times[k])
        r, slope = plan.road[k], plan.slope[min(k, n_samples - 1)]
        # the plant as the controller sees it: the current in effect just before t_k (the
        # last piece's segment, which holds the previous command and reaches the road at t_k)
        _, f, cur = system.evaluate(t, s, mode, last_seg)
        y = system.outputs(s, r, f)
        yl = y.tolist()
        if observer is not None:
            est = observer.step([yl[i] for i in i_body], [yl[i] for i in i_wheel],
                                [yl[i] for i in i_defl])
            theta, phi, zs, zus, v = est.theta, est.phi, est.zdot_s, est.zdot_us, est.v
        else:
            theta, phi = yl[i_theta], yl[i_phi]
            zs, zus, v = [yl[i] for i in i_vs], [yl[i] for i in i_vus], [yl[i] for i in i_rate]
        i_cmd, i_vert, i_att = laws.command_currents(strategy, cp, theta, phi, zs, zus, v)
        i_cl = system.clamp(i_cmd)
        if k == 0:
            s[n:] = i_cl  # the lags start at the first command: no transient
        seg = system.segment(t, r, slope, i_cl)
        released = False
        if mode.stuck.any():
            stuck_before = mode.stuck.copy()
            run.release(t, s, mode, seg)  # the yield band follows the current
            released = bool(np.any(stuck_before != mode.stuck))
        # recorded: the right limit, with the command issued at t_k
        if k == 0 or jumps or released:
            _, f, cur = system.evaluate(t, s, mode, seg)
            y = system.outputs(s, r, f)
        Y[k], R[k], Fs[k] = y, r, f
        Ie[k] = np.where(system.passive, 0.0, cur)
        stuck_rec[k] = mode.stuck
        ctrl["I_cmd"][k], ctrl["I_vertical"][k], ctrl["I_attitude"][k] = i_cmd, i_vert, i_att
        ctrl["defl_rate_used"][k] = v
        theta_used[k], phi_used[k] = theta, phi
        if k == n_samples:
            break
        if plan.single[k]:
            s = run.advance(t, float(times[k + 1]), s, mode, seg)
            last_seg = seg
        else:
            for a, b, r0, sl in rd.pieces(t, float(times[k + 1])):
                last_seg = system.segment(a, r0, sl, i_cl)
                s = run.advance(a, b, s, mode, last_seg)

    full = {f"road_{c}": R[:, j] for j, c in enumerate(CORNERS)}
    full.update({f"vehicle.{name}": Y[:, i] for i, name in enumerate(vehicle.OUTPUT_NAMES)})
    for j, c in enumerate(CORNERS):
        full[f"damper_{c}.F"] = Fs[:, j]
        full[f"damper_{c}.I_eff"] = Ie[:, j]
        for key, arr in ctrl.items():
            full[f"controller.{key}_{c}"] = arr[:, j]
        full[f"reference.stuck_{c}"] = stuck_rec[:, j]
    full["controller.theta_used"] = theta_used
    full["controller.phi_used"] = phi_used
    metrics = metrics_from_series(full, METRICS)
    series = {name: full[name].copy() for name in record}
    return ReferenceResult(time=times, series=series, metrics=metrics, setup=setup,
                           wall_time_s=_time.perf_counter() - started, n_rhs=system.n_rhs,
                           n_events=run.n_events,
                           stuck_time={c: float(stuck_rec[:-1, j].sum() * period)
                                       for j, c in enumerate(CORNERS)})
