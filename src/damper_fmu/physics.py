"""MR damper: the hyperbolic-tangent model of the paper's eq. (11). No FMI code here.

    F = alpha(I) * tanh(beta * v + delta * sign(x)) + c(I) * v + k * x + f0      (11)

with ``x`` the damper (suspension) deflection, positive in extension [m], ``v`` its rate
[m/s] and ``F`` the damper force, positive in extension (it pulls the body down and the
wheel up). The current enters through the coefficients, linear in the effective coil
current ``I`` [A]:

    alpha(I) = alpha_0 + alpha_1 * I        c(I) = c_0 + c_1 * I

The effective current follows the commanded one through a first-order lag (coil
inductance and field build-up), ``tau * dI/dt = I_cmd - I``, discretised exactly for a
command held over the step. ``tau = 0`` disables the lag.

Coefficient values
------------------
The paper gives none. The defaults are identified (``mr-cosim identify-damper``, method
in ``cosim/studies/damper_identification.py``) so that the damper's *equivalent viscous damping*
over the suspension velocities met on the ISO 8608 class D road at 40 km/h is the paper's
optimal range: 1200 N*s/m at 0 A and 2700 N*s/m at 1 A. Equivalent damping is the
energy-equivalent (statistical) linearisation ``c_eq = E[F v] / E[v^2]`` for a Gaussian
suspension velocity of the RMS that the passive car (1800 N*s/m) has on that road,
0.411 m/s (covariance analysis of the linear plant). beta, delta and the share of the
tanh (field-dependent yield) term in c_eq (30 % at 0 A, 65 % at 1 A) are chosen, not
identified: they fix the loop shape of Fig. 3, which the paper shows only as a picture.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields


@dataclass(frozen=True)
class DamperParams:
    """MR damper coefficients (eq. 11). Defaults: identified as described in the module doc."""

    alpha_0: float = 185.12  # tanh-term amplitude at 0 A [N]
    alpha_1: float = 717.35  # its growth per ampere [N/A]
    c_0: float = 840.0  # viscous coefficient at 0 A [N*s/m]
    c_1: float = 105.0  # its growth per ampere [N*s/(m*A)]
    beta: float = 25.0  # slope of the tanh term [s/m]
    delta: float = 0.3  # hysteresis half-width of eq. (11) [-]
    stiffness: float = 0.0  # k of eq. (11); 0: the coil spring carries all stiffness [N/m]
    bias_force: float = 0.0  # f0 of eq. (11); 0: coordinates are taken from static equilibrium [N]
    i_max: float = 1.0  # largest coil current; commands are clamped to [0, i_max] [A]
    time_constant: float = 0.010  # lag from commanded to effective current; 0 disables it [s]
    passive_damping: float = 1800.0  # viscous coefficient in passive mode [N*s/m]

    _BOUNDS = {
        "alpha_0": (0.0, False, 1e5, "N"),
        "alpha_1": (0.0, False, 1e5, "N/A"),
        "c_0": (0.0, False, 1e6, "N*s/m"),
        "c_1": (-1e6, False, 1e6, "N*s/(m*A)"),
        "beta": (0.0, True, 1e4, "s/m"),
        "delta": (0.0, False, 100.0, "1"),
        "stiffness": (0.0, False, 1e7, "N/m"),
        "bias_force": (-1e5, False, 1e5, "N"),
        "i_max": (0.0, True, 100.0, "A"),
        "time_constant": (0.0, False, 10.0, "s"),
        "passive_damping": (0.0, False, 1e6, "N*s/m"),
    }

    def __post_init__(self):
        for f in fields(self):
            value = getattr(self, f.name)
            lo, strict, hi, unit = self._BOUNDS[f.name]
            ok = isinstance(value, (int, float)) and math.isfinite(value)
            ok = ok and (value > lo if strict else value >= lo) and value <= hi
            if not ok:
                op = ">" if strict else ">="
                raise ValueError(
                    f"{f.name} must be {op} {lo:g} {unit} and <= {hi:g} {unit} but was {value}"
                )
        if self.c_0 + self.c_1 * self.i_max < 0:
            raise ValueError(
                f"c_0 + c_1 * i_max must be >= 0 N*s/m but was {self.c_0 + self.c_1 * self.i_max}"
            )


def bounds(name: str) -> tuple:
    """(min, max, unit) of a :class:`DamperParams` field, for the FMU's model description.

    FMI's min is inclusive; a strict lower bound ``x > lo`` is declared as the next double
    above ``lo`` (5e-324 for ``> 0``), which is the same set of values: the declared range
    is exactly the one :meth:`DamperParams.__post_init__` enforces."""
    lo, strict, hi, unit = DamperParams._BOUNDS[name]
    return (math.nextafter(lo, math.inf) if strict else lo), hi, unit


def _sign(x: float) -> float:
    return 1.0 if x > 0 else (-1.0 if x < 0 else 0.0)


def mr_force(x: float, v: float, current: float, p: DamperParams) -> float:
    """Damper force of eq. (11) [N] at deflection ``x`` [m], rate ``v`` [m/s], current [A]."""
    alpha = p.alpha_0 + p.alpha_1 * current
    c = p.c_0 + p.c_1 * current
    return alpha * math.tanh(p.beta * v + p.delta * _sign(x)) + c * v + p.stiffness * x \
        + p.bias_force


def passive_force(v: float, p: DamperParams) -> float:
    """Plain viscous damper [N]: the passive baseline."""
    return p.passive_damping * v


def clamp_current(current: float, p: DamperParams) -> float:
    """The command limited to [0, i_max] [A]."""
    return min(max(current, 0.0), p.i_max)


def lag_decay(h: float, tau: float) -> float:
    """``exp(-h / tau)``: the share of the current's distance to its command that is left
    after a step of ``h`` [s] (the FMU computes it once per step size); 0 without a lag."""
    return math.exp(-h / tau) if tau > 0.0 else 0.0


def lag_step(i_eff: float, i_cmd: float, h: float, tau: float, decay=None) -> float:
    """Exact step of ``tau dI/dt = I_cmd - I`` over ``h`` [s] with ``I_cmd`` held [A].
    ``decay``: :func:`lag_decay` of ``h`` and ``tau`` if already known."""
    if tau <= 0.0:
        return i_cmd
    return i_cmd + (i_eff - i_cmd) * (lag_decay(h, tau) if decay is None else decay)


def equivalent_damping(p: DamperParams, current: float, sigma_v: float, order: int = 80) -> float:
    """Energy-equivalent viscous damping ``E[F v] / E[v^2]`` [N*s/m] for Gaussian ``v``.

    ``v ~ N(0, sigma_v^2)`` [m/s]; ``x`` is independent of ``v`` (true for a stationary
    Gaussian process at one instant) and symmetric, so ``sign(x)`` is +1 or -1 with equal
    probability. ``k x`` and ``f0`` do no work on average. Gauss-Hermite quadrature.
    """
    import numpy as np  # here, not at module level: the FMU itself needs only the stdlib

    nodes, weights = np.polynomial.hermite_e.hermegauss(order)  # weight exp(-t^2/2)
    weights = weights / weights.sum()
    v = sigma_v * nodes
    tanh_mean = 0.5 * (np.tanh(p.beta * v + p.delta) + np.tanh(p.beta * v - p.delta))
    alpha = p.alpha_0 + p.alpha_1 * current
    c = p.c_0 + p.c_1 * current
    return float(c + alpha * np.sum(weights * tanh_mean * v) / sigma_v ** 2)


def tanh_gain(beta: float, delta: float, sigma_v: float, order: int = 80) -> float:
    """``E[tanh-term * v] / E[v^2]`` per newton of alpha [1/(m/s)]: c_eq = c + alpha * this."""
    return equivalent_damping(
        DamperParams(alpha_0=1.0, alpha_1=0.0, c_0=0.0, c_1=0.0, beta=beta, delta=delta),
        0.0, sigma_v, order)


def identify(sigma_v: float, c_eq_off: float = 1200.0, c_eq_on: float = 2700.0,
             i_on: float = 1.0, share_off: float = 0.30, share_on: float = 0.65,
             beta: float = 25.0, delta: float = 0.3) -> DamperParams:
    """Coefficients whose equivalent damping at ``sigma_v`` is ``c_eq_off`` at 0 A and
    ``c_eq_on`` at ``i_on`` [A], the tanh term carrying ``share_off`` / ``share_on`` of it.

    ``c_eq(I) = c(I) + alpha(I) * g`` with ``g = tanh_gain(beta, delta, sigma_v)``, linear
    in the four unknowns, so the solution is closed-form.
    """
    g = tanh_gain(beta, delta, sigma_v)
    a_off, a_on = share_off * c_eq_off / g, share_on * c_eq_on / g
    c_off, c_on = (1 - share_off) * c_eq_off, (1 - share_on) * c_eq_on
    return DamperParams(alpha_0=a_off, alpha_1=(a_on - a_off) / i_on, c_0=c_off,
                        c_1=(c_on - c_off) / i_on, beta=beta, delta=delta, i_max=i_on)
