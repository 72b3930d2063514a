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
  deflection and its rate (:func:`cosim.car.reference_model.mr_force_array` is
  ``damper_fmu.physics.mr_force`` on arrays), or ``F = passive_damping v`` in passive mode.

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
- a crossing slower than :data:`cosim.car.reference_model.STICK_SPEED` (1e-4 m/s) where
  the damper can hold the corner *sticks* it: ``x = v = 0`` (a plastic impact removes the
  residual rate, below 0.02 N*s), the damper force is the constraint force that keeps
  ``v' = 0``; at ``t = 0`` every MR corner starts stuck (the car is at rest);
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

The modules: this one runs the reference (`simulate_reference`, `ReferenceResult`);
`cosim.car.reference_setup` resolves its parameters; `cosim.car.reference_model` holds
the continuous part and its events.

One reason to change: what a reference run takes and gives (its arguments, the sample
loop of the controller, what it records).
"""
from __future__ import annotations

import time as _time
from dataclasses import dataclass, field
from typing import Dict, Mapping, Optional, Sequence, Tuple

import numpy as np

from controller_fmu import control_laws as laws
from controller_fmu import observer as obs
from cosim.car.constants import CORNERS, DEFAULT_RECORD
from cosim.car.metrics import METRICS, metrics_from_series
from cosim.car.reference_model import (OUTPUT_INDEX, ContinuousSystem, EventIntegrator, Mode,
                                       RoadPieces, output_indices)
from cosim.car.reference_setup import ReferenceSetup, resolve_parameters
from cosim.car.road import RoadProfile
from cosim.engine.params import positive
from cosim.errors import UsageError
from vehicle_fmu import physics as vehicle

__all__ = ["RECORDABLE", "ReferenceResult", "simulate_reference"]

#: The wall time of a 20 s run at the 1 ms sample period (RK45, rtol 1e-7) is what
#: ``mr-cosim bench`` reports as ``reference_s``; 140 000 right-hand-side calls (passive)
#: and 152 000 calls plus ~600 crossing/stick events (skyhook, combined): about 0.2 ms of
#: Python per 1 ms sample interval, most of it solve_ivp's own per-call overhead and the 7
#: calls of one RK45 step.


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

    system = ContinuousSystem(setup)
    run = EventIntegrator(system, method, rtol, atol)
    rd = RoadPieces(road)
    n = system.n
    cp, strategy = setup.controller, setup.controller.strategy
    observer = obs.StateObserver(setup.observer) if setup.use_observer else None
    corners_input = setup.observer.body_input == obs.BodyAccelerationInput.CORNERS
    i_body = ([OUTPUT_INDEX[f"a_s_{c}"] for c in CORNERS] if corners_input
              else [OUTPUT_INDEX["a_g"], OUTPUT_INDEX["alpha_theta"], OUTPUT_INDEX["alpha_phi"]])
    i_wheel, i_defl = output_indices("a_us"), output_indices("defl")
    i_vs, i_vus, i_rate = output_indices("v_s"), output_indices("v_us"), output_indices("defl_rate")
    i_theta, i_phi = OUTPUT_INDEX["theta"], OUTPUT_INDEX["phi"]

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
    mode = Mode(side=np.ones(4), stuck=system.relay.copy())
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
