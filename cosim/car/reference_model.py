"""The continuous part of the monolithic reference (`cosim.car.reference`, whose docstring
gives the method): the plant and the damper lags as one right-hand side, eq. (11) on
arrays (`mr_force_array`), the modes of the corners (free on one side of ``x = 0``, or
stuck) and the events between them (zero crossings, sticking, release) around solve_ivp,
and the road as linear pieces between its knots.

One reason to change: the equations the reference integrates and how it integrates them.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Optional, Sequence

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from cosim.car.constants import CORNERS
from cosim.car.reference_setup import ReferenceSetup
from cosim.car.road import RoadProfile
from damper_fmu import physics as damper
from vehicle_fmu import physics as vehicle

__all__ = ["OUTPUT_INDEX", "STICK_SPEED", "ContinuousSystem", "EventIntegrator", "Mode",
           "RoadPieces", "mr_force_array", "output_indices"]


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


# ------------------------------------------------------------------------- the simulation

OUTPUT_INDEX = {name: i for i, name in enumerate(vehicle.OUTPUT_NAMES)}

#: A deflection zero crossing slower than this [m/s], at a corner whose damper can hold it
#: (the constraint force within the yield band), ends the bounces and starts a stick phase.
STICK_SPEED = 1e-4
_X_TOL = 1e-12  # [m] a dip of the deflection across zero shallower than this is no crossing
_GRID = 33  # points of the dense output searched for the first event of a piece
_MAX_EVENTS = 10_000  # per sample interval; more means a Zeno-like run the reference cannot do


def output_indices(kind: str) -> list:
    """The indices in `OUTPUT_INDEX` of the plant output ``<kind>_<corner>`` of the four corners."""
    return [OUTPUT_INDEX[f"{kind}_{c}"] for c in CORNERS]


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
class Mode:
    """The discrete state of the corners: which stick, and the sign of the others' deflection."""

    side: np.ndarray  # +1 / -1: sign(defl) of a free corner on this piece
    stuck: np.ndarray  # bool: deflection and its rate held at 0 by the damper


class ContinuousSystem:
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
        self.Gd[:, :n] = self.Cy[output_indices("defl")]
        self.Gv = np.zeros((4, N))
        self.Gv[:, :n] = self.Cy[output_indices("defl_rate")]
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
    def evaluate(self, t, s, mode: Mode, seg: _Segment):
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

    def rhs(self, mode: Mode, seg: _Segment):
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


class EventIntegrator:
    """One reference run: the mode logic around solve_ivp."""

    def __init__(self, system: ContinuousSystem, method: str, rtol: float, atol: float):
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
        trial = Mode(mode.side.copy(), mode.stuck | corners)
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


class RoadPieces:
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
