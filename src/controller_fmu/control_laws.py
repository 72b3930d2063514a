"""Semi-active control laws of the MR-suspension controller (paper Sec. IV).

Pure Python, standard library only: this module runs inside an FMU in other people's Pythons.
Every law is a memoryless function of the current sample, so the controller itself has no state
to save for FMI get/set FMU state (the observer in :mod:`observer` has).

Conventions (fixed project-wide)
--------------------------------
- Corners in the order FL, FR, RL, RR (i = 1..4 of the paper: left front, right front, left rear,
  right rear); every 4-sequence in this package is in that order.
- z up positive; theta > 0 nose up (pitch); phi > 0 left side up (roll).
- Corner body heave ``z_s_i = z_g + a_i*theta + s_i*phi`` with
  ``a = (l_f, l_f, -l_r, -l_r)`` and ``s = (+b_f/2, -b_f/2, +b_r/2, -b_r/2)``
  (small angles; the same map holds for velocities and accelerations). These are the conventions
  that eqs. (2), (3) and (13) force together.
- Suspension deflection ``x_i = z_s_i - z_us_i`` (positive in extension) and deflection rate
  ``v_i = dx_i/dt`` (the paper's ``v_12``; ``v < 0`` is compressing).
- Paper geometry defaults (Sec. II.C): l_f = 1.2496 m, l_r = 1.4984 m, b_f = 1.615 m,
  b_r = 1.61 m; b_f and b_r are track widths (the paper calls them "wheelbases").

Laws
----
- skyhook, eq. (12); groundhook and the hybrid skyhook-groundhook law (the vertical controllers
  the paper proposes as future work in Sec. V.B); a passive constant current;
- the attitude (angle) controller, eq. (13), for all four corners;
- the mixing rules (1)-(4) of Sec. IV.B and the limit to [I_min, I_max] (Fig. 4);
- :func:`command_currents`, the one call the FMU makes per step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum
from typing import NamedTuple, Optional, Sequence, Tuple

__all__ = [
    "PAPER_L_F",
    "PAPER_L_R",
    "PAPER_B_F",
    "PAPER_B_R",
    "Corner",
    "Strategy",
    "ControllerParams",
    "check_geometry",
    "corner_arms",
    "to_corners",
    "skyhook_current",
    "groundhook_current",
    "hybrid_current",
    "passive_current",
    "attitude_current",
    "attitude_currents",
    "mix_currents",
    "limit_current",
    "command_currents",
]

# Paper Sec. II.C, mid-size vehicle.
PAPER_L_F = 1.2496  # distance centre of gravity to front axle [m]
PAPER_L_R = 1.4984  # distance centre of gravity to rear axle [m]
PAPER_B_F = 1.615  # front track width [m]
PAPER_B_R = 1.61  # rear track width [m]

Quad = Tuple[float, float, float, float]


class Corner(IntEnum):
    """Suspension corners; the value is the index into every 4-sequence."""

    FL = 0  # left front, paper i = 1
    FR = 1  # right front, paper i = 2
    RL = 2  # left rear, paper i = 3
    RR = 3  # right rear, paper i = 4


class Strategy(IntEnum):
    """Control strategy; the values are stable codes for the FMU's Integer parameter."""

    PASSIVE = 0  # constant current I_passive
    SKYHOOK = 1  # eq. (12) at every corner
    COMBINED = 2  # the paper's controller: eq. (12) mixed with eq. (13) by rules (1)-(4)
    GROUNDHOOK = 3  # groundhook at every corner (Sec. V.B, future work)
    HYBRID = 4  # skyhook-groundhook hybrid at every corner (Sec. V.B, future work)


_STRATEGY_CHOICES = ", ".join(f"{s.value} ({s.name})" for s in Strategy)


def _as_strategy(value) -> Strategy:
    """Return ``value`` as a :class:`Strategy`, or raise ValueError naming the allowed codes."""
    if isinstance(value, Strategy):
        return value
    try:
        if isinstance(value, bool) or int(value) != value:
            raise ValueError
        return Strategy(int(value))
    except (TypeError, ValueError, OverflowError):
        raise ValueError(f"strategy must be one of {_STRATEGY_CHOICES} but was {value!r}") from None


def _require(ok: bool, message: str) -> None:
    if not ok:
        raise ValueError(message)


def check_geometry(l_f: float, l_r: float, b_f: float, b_r: float) -> None:
    """Validate the corner geometry (shared by the controller and the observer parameters).

    Parameters
    ----------
    l_f, l_r : float
        Distances from the centre of gravity to the front and rear axles [m].
    b_f, b_r : float
        Front and rear track widths [m].

    Raises
    ------
    ValueError
        If a value is not finite and > 0; the message names the field and the value.
    """
    for name, value in (("l_f", l_f), ("l_r", l_r), ("b_f", b_f), ("b_r", b_r)):
        _require(
            value > 0.0 and math.isfinite(value),
            f"{name} must be finite and > 0 m but was {value!r}",
        )


def corner_arms(l_f: float, l_r: float, b_f: float, b_r: float) -> Tuple[Quad, Quad]:
    """Pitch and roll lever arms of the four corners.

    Parameters
    ----------
    l_f, l_r : float
        Distances from the centre of gravity to the front and rear axles [m].
    b_f, b_r : float
        Front and rear track widths [m].

    Returns
    -------
    a : tuple of 4 float
        Pitch arms ``(l_f, l_f, -l_r, -l_r)`` [m], FL, FR, RL, RR.
    s : tuple of 4 float
        Roll arms ``(b_f/2, -b_f/2, b_r/2, -b_r/2)`` [m], FL, FR, RL, RR.
    """
    return (l_f, l_f, -l_r, -l_r), (0.5 * b_f, -0.5 * b_f, 0.5 * b_r, -0.5 * b_r)


def to_corners(centre: float, pitch: float, roll: float, a: Sequence[float],
               s: Sequence[float]) -> Quad:
    """Rigid-body map from the centre of gravity to the corners, ``c_i = centre + a_i*pitch + s_i*roll``.

    Valid for displacements (z_g [m], theta [rad], phi [rad] -> z_s_i [m]), velocities
    ([m/s], [rad/s] -> [m/s]) and accelerations ([m/s^2], [rad/s^2] -> [m/s^2]), small angles.

    Parameters
    ----------
    centre : float
        Heave quantity at the centre of gravity [m], [m/s] or [m/s^2].
    pitch, roll : float
        Matching pitch and roll quantity [rad], [rad/s] or [rad/s^2].
    a, s : sequence of 4 float
        Lever arms from :func:`corner_arms` [m].

    Returns
    -------
    tuple of 4 float
        The corner quantities FL, FR, RL, RR, in the unit of ``centre``.
    """
    a0, a1, a2, a3 = a
    s0, s1, s2, s3 = s
    return (
        centre + a0 * pitch + s0 * roll,
        centre + a1 * pitch + s1 * roll,
        centre + a2 * pitch + s2 * roll,
        centre + a3 * pitch + s3 * roll,
    )


@dataclass(frozen=True)
class ControllerParams:
    """Parameters of the combined vertical and attitude controller (paper Sec. IV).

    Defaults: alpha from Sec. IV.B ("alpha is adopted as 0.75"), currents from the tested range
    of Sec. III (0 A to 1 A), geometry from Sec. II.C.
    """

    strategy: Strategy = Strategy.COMBINED  # control strategy, see Strategy [-]
    alpha: float = 0.75  # mixing factor of rule (3), in [0, 1] [-]
    i_min: float = 0.0  # minimum coil current, >= 0 [A]
    i_max: float = 1.0  # maximum coil current, > i_min [A]
    i_passive: Optional[float] = None  # PASSIVE current in [i_min, i_max]; None means i_min [A]
    gamma: float = 0.5  # skyhook weight of the hybrid law, in [0, 1] [-]
    l_f: float = PAPER_L_F  # centre of gravity to front axle [m]
    l_r: float = PAPER_L_R  # centre of gravity to rear axle [m]
    b_f: float = PAPER_B_F  # front track width [m]
    b_r: float = PAPER_B_R  # rear track width [m]

    def __post_init__(self) -> None:
        object.__setattr__(self, "strategy", _as_strategy(self.strategy))
        # [0, 1], the range the FMU declares: 0 makes rule (3) give i_min, 1 makes
        # it give i_max (the vertical controller alone)
        _require(0.0 <= self.alpha <= 1.0, f"alpha must be in [0, 1] but was {self.alpha!r}")
        _require(
            self.i_min >= 0.0 and math.isfinite(self.i_min),
            f"i_min must be finite and >= 0 A but was {self.i_min!r}",
        )
        _require(
            self.i_max > self.i_min and math.isfinite(self.i_max),
            f"i_max must be finite and > i_min ({self.i_min!r} A) but was {self.i_max!r}",
        )
        if self.i_passive is not None:
            _require(
                self.i_min <= self.i_passive <= self.i_max,
                f"i_passive must be in [i_min, i_max] = [{self.i_min!r}, {self.i_max!r}] A "
                f"but was {self.i_passive!r}",
            )
        _require(0.0 <= self.gamma <= 1.0, f"gamma must be in [0, 1] but was {self.gamma!r}")
        check_geometry(self.l_f, self.l_r, self.b_f, self.b_r)
        # derived look-up tables of command_currents (not a field: no effect on ==, hash, repr)
        object.__setattr__(self, "_lookup", _Lookup.of(self))

    @property
    def passive_current(self) -> float:
        """The current of the PASSIVE strategy: ``i_passive``, or ``i_min`` if None [A]."""
        return self.i_min if self.i_passive is None else self.i_passive


# --- vertical controllers ---------------------------------------------------------------------

def _skyhook_on(zdot_s: float, zdot_us: float) -> bool:
    # eq. (12): I_max when zdot_s*(zdot_s - zdot_us) >= 0
    return zdot_s * (zdot_s - zdot_us) >= 0.0


def _groundhook_on(zdot_s: float, zdot_us: float) -> bool:
    # groundhook: I_max when -zdot_us*(zdot_s - zdot_us) >= 0
    return -zdot_us * (zdot_s - zdot_us) >= 0.0


def skyhook_current(zdot_s: float, zdot_us: float, params: ControllerParams) -> float:
    """On/off skyhook of one corner, eq. (12).

    ``I = I_max`` if ``zdot_s*(zdot_s - zdot_us) >= 0`` else ``I_min``.

    Parameters
    ----------
    zdot_s : float
        Body (sprung mass) vertical velocity at the corner [m/s].
    zdot_us : float
        Wheel (unsprung mass) vertical velocity [m/s].
    params : ControllerParams
        Supplies ``i_min`` and ``i_max`` [A].

    Returns
    -------
    float
        ``params.i_max`` or ``params.i_min`` [A].
    """
    return params.i_max if _skyhook_on(zdot_s, zdot_us) else params.i_min


def groundhook_current(zdot_s: float, zdot_us: float, params: ControllerParams) -> float:
    """On/off groundhook of one corner.

    ``I = I_max`` if ``-zdot_us*(zdot_s - zdot_us) >= 0`` else ``I_min``: the damper is hard when
    its force, which opposes the deflection rate, also opposes the wheel velocity. The paper
    proposes a groundhook vertical controller as future work (Sec. V.B).

    Parameters
    ----------
    zdot_s : float
        Body vertical velocity at the corner [m/s].
    zdot_us : float
        Wheel vertical velocity [m/s].
    params : ControllerParams
        Supplies ``i_min`` and ``i_max`` [A].

    Returns
    -------
    float
        ``params.i_max`` or ``params.i_min`` [A].
    """
    return params.i_max if _groundhook_on(zdot_s, zdot_us) else params.i_min


def hybrid_current(zdot_s: float, zdot_us: float, params: ControllerParams) -> float:
    """On/off hybrid skyhook-groundhook of one corner.

    ``I = I_min + (I_max - I_min)*(gamma*sky_on + (1 - gamma)*ground_on)`` with ``sky_on`` and
    ``ground_on`` (0 or 1) the decisions of :func:`skyhook_current` and
    :func:`groundhook_current`: the usual on/off hybrid of Ahmadian, the "mixed sky-ground hook
    controller" the paper proposes as future work (Sec. V.B). ``gamma = 1`` is skyhook,
    ``gamma = 0`` groundhook.

    Since ``zdot_s*r - zdot_us*r = r**2 >= 0`` for ``r = zdot_s - zdot_us``, at least one of the
    two decisions is always on, so the current never falls below
    ``I_min + (I_max - I_min)*min(gamma, 1 - gamma)``.

    Parameters
    ----------
    zdot_s : float
        Body vertical velocity at the corner [m/s].
    zdot_us : float
        Wheel vertical velocity [m/s].
    params : ControllerParams
        Supplies ``i_min``, ``i_max`` [A] and ``gamma`` [-].

    Returns
    -------
    float
        The current, in [i_min, i_max] [A].
    """
    return _hybrid_value(_skyhook_on(zdot_s, zdot_us), _groundhook_on(zdot_s, zdot_us), params)


def _hybrid_value(sky_on: bool, ground_on: bool, params: ControllerParams) -> float:
    # the hybrid current for the two on/off decisions
    weight = 0.0
    if sky_on:
        weight += params.gamma
    if ground_on:
        weight += 1.0 - params.gamma
    return params.i_min + (params.i_max - params.i_min) * weight


def passive_current(params: ControllerParams) -> float:
    """Constant current of the PASSIVE strategy, ``params.passive_current`` [A]."""
    return params.passive_current


# --- attitude (angle) controller, eq. (13) ------------------------------------------------------

def _eq13_compression(theta: float, phi: float, pitch_arc: float, roll_arc: float) -> bool:
    """The branch table of eq. (13) for the left front corner, literally.

    Returns True for the branches with I = I_max for v < 0 and I = I_min (the paper's 0) for
    v >= 0 (the corner is in compression and I_max holds it when it keeps compressing), False for
    those with I_min for v < 0 and I_max for v >= 0 (tension); :func:`_eq13_left_front` applies
    the sign of v. ``pitch_arc`` is ``|l*theta|`` and ``roll_arc`` is ``half_b*phi`` (the
    arcs the table compares). The paper's last branch compares ``|l_f*theta|`` with
    ``b_f/2*phi`` although phi < 0 there, which makes it always true; it needs ``|b_f/2*phi|``
    (a typo of the paper; decided here, tested in tests/unit/test_control_laws.py).
    """
    if theta < 0.0 and phi < 0.0:
        return True  # v < 0: I_max; v >= 0: I = 0 (I_min)
    if theta < 0.0 and phi >= 0.0:
        # |l*theta| >= b/2*phi -- v < 0: I_max; v >= 0: I_min
        # |l*theta| <  b/2*phi -- v < 0: I_min; v >= 0: I_max
        return pitch_arc >= roll_arc
    if theta >= 0.0 and phi >= 0.0:
        return False  # v < 0: I_min; v >= 0: I_max
    # theta >= 0, phi < 0 (and, since no test above holds for NaN, any NaN angle)
    # |l*theta| >= |b/2*phi| (typo fix) -- v < 0: I_min; v >= 0: I_max
    # |l*theta| <  |b/2*phi|            -- v < 0: I_max; v >= 0: I_min
    return not pitch_arc >= abs(roll_arc)


def _eq13_left_front(theta: float, phi: float, l: float, half_b: float, v: float) -> bool:
    """Eq. (13) for the left front corner; True means I = I_max, False I = I_min.

    ``l`` is l_f and ``half_b`` is b_f/2 for the left front corner; the other corners call this
    with mirrored angles (see :func:`attitude_current`). The branch table is
    :func:`_eq13_compression`; in compression the current is I_max for ``v < 0``, in tension
    for ``v >= 0``.
    """
    if _eq13_compression(theta, phi, abs(l * theta), half_b * phi):
        return v < 0.0
    return v >= 0.0


def _attitude_on(corner: int, theta: float, phi: float, v: float,
                 params: ControllerParams) -> bool:
    if corner == 0:  # FL: eq. (13) as printed
        return _eq13_left_front(theta, phi, params.l_f, 0.5 * params.b_f, v)
    if corner == 1:  # FR: roll sign mirrored
        return _eq13_left_front(theta, -phi, params.l_f, 0.5 * params.b_f, v)
    if corner == 2:  # RL: pitch sign mirrored, rear geometry
        return _eq13_left_front(-theta, phi, params.l_r, 0.5 * params.b_r, v)
    if corner == 3:  # RR: both mirrored, rear geometry
        return _eq13_left_front(-theta, -phi, params.l_r, 0.5 * params.b_r, v)
    raise ValueError(f"corner must be one of 0 (FL), 1 (FR), 2 (RL), 3 (RR) but was {corner!r}")


def attitude_current(corner: int, theta: float, phi: float, v: float,
                     params: ControllerParams) -> float:
    """Attitude (angle) controller of one corner, eq. (13).

    The paper gives the rule for the left front corner as a branch table: the signs of theta and
    phi, and, when they differ, the comparison of the angle-induced arc lengths ``|l_f*theta|``
    and ``b_f/2*phi``, tell whether the corner is in compression or in tension compared with its
    un-deformed state; the sign of the deflection rate ``v`` tells whether it keeps moving that
    way. That table is implemented literally (with I = I_min where the paper writes 0, and with
    the paper's typo fixed, ``|b_f/2*phi|`` in the last branch).

    Derivation of the other corners by symmetry. At the left front corner the attitude moves the
    body by ``d_FL = l_f*theta + (b_f/2)*phi``, and the table classifies the sign of ``d_FL``
    from the signs and sizes of its two terms. At the other corners
    (``d_i = a_i*theta + s_i*phi``, see :func:`corner_arms`):

    - FR: ``d_FR = l_f*theta + (b_f/2)*(-phi)``: the left front table with phi -> -phi
      (mirror the roll sign), same l_f and b_f;
    - RL: ``d_RL = l_r*(-theta) + (b_r/2)*phi``: the table with theta -> -theta (mirror the pitch
      sign) and l_f -> l_r, b_f -> b_r;
    - RR: ``d_RR = l_r*(-theta) + (b_r/2)*(-phi)``: theta -> -theta, phi -> -phi, l_r, b_r.

    Each corner therefore evaluates the printed table at its mirrored angles; a zero mirrored
    angle (-0.0) falls in the ">= 0" branch, like a zero angle at the left front corner.

    Relation to the deflection formulation. Equivalently, the corner is "in compression" when
    ``d_i < 0`` and the rule gives I_max when the suspension keeps moving away from its original
    state (``d < 0 and v < 0``, or ``d >= 0 and v >= 0``). The two agree everywhere except on a
    tie of the arcs in the branch "pitch arc < 0, roll arc > 0", i.e. ``d_i == 0`` with
    ``a_i*theta < 0`` (FL: theta < 0 and l_f*|theta| == b_f/2*phi; FR: theta < 0, phi < 0;
    RL: theta > 0, phi > 0; RR: theta > 0, phi < 0, each with equal arcs): the table's ``>=``
    counts the tie as compression (the pitch arc decides), while ``d >= 0`` counts it as
    tension. In the other mixed branch the table's ``>=`` counts the tie as tension, like the
    deflection formulation, and at theta = phi = 0 both give tension. Decision: the paper's
    table is the specification, so the tie counts as compression; it is a set of measure zero
    and the deflection formulation is used only in the tests.

    Parameters
    ----------
    corner : int or Corner
        0 (FL), 1 (FR), 2 (RL) or 3 (RR).
    theta : float
        Pitch angle, > 0 nose up [rad].
    phi : float
        Roll angle, > 0 left side up [rad].
    v : float
        Suspension deflection rate of the corner, < 0 compressing [m/s].
    params : ControllerParams
        Supplies ``i_min``, ``i_max`` [A] and ``l_f``, ``l_r``, ``b_f``, ``b_r`` [m].

    Returns
    -------
    float
        ``params.i_max`` or ``params.i_min`` [A].
    """
    return params.i_max if _attitude_on(corner, theta, phi, v, params) else params.i_min


def attitude_currents(theta: float, phi: float, v: Sequence[float],
                      params: ControllerParams) -> Quad:
    """Eq. (13) at the four corners, see :func:`attitude_current`.

    Parameters
    ----------
    theta : float
        Pitch angle, > 0 nose up [rad].
    phi : float
        Roll angle, > 0 left side up [rad].
    v : sequence of 4 float
        Deflection rates FL, FR, RL, RR, < 0 compressing [m/s].
    params : ControllerParams
        Currents [A] and geometry [m].

    Returns
    -------
    tuple of 4 float
        ``i_max`` or ``i_min`` per corner [A].
    """
    i_max, i_min = params.i_max, params.i_min
    return tuple(  # type: ignore[return-value]
        i_max if _attitude_on(k, theta, phi, v[k], params) else i_min for k in range(4)
    )


# --- mixing and limit (Sec. IV.B, Fig. 4) --------------------------------------------------------

def _is_i_max(current: float, name: str, params: ControllerParams) -> bool:
    if current == params.i_max:
        return True
    if current == params.i_min:
        return False
    raise ValueError(
        f"{name} must be i_min ({params.i_min!r} A) or i_max ({params.i_max!r} A) "
        f"but was {current!r}"
    )


def mix_currents(i_vertical: float, i_attitude: float, params: ControllerParams) -> float:
    """Mix the vertical and the attitude decision of one corner, rules (1)-(4) of Sec. IV.B.

    ======================  ======================  ================
    vertical controller     attitude controller     mixed current
    ======================  ======================  ================
    I_max                   I_max                   I_max       (1)
    I_min                   I_min                   I_min       (2)
    I_max                   I_min                   alpha*I_max (3)
    I_min                   I_max                   I_min       (4)
    ======================  ======================  ================

    The result is not limited; :func:`limit_current` does that (rule (3) gives less than I_min
    when ``alpha*i_max < i_min``).

    Parameters
    ----------
    i_vertical : float
        Skyhook current, exactly ``params.i_max`` or ``params.i_min`` [A].
    i_attitude : float
        Attitude-controller current, exactly ``params.i_max`` or ``params.i_min`` [A].
    params : ControllerParams
        Supplies ``i_min``, ``i_max`` [A] and ``alpha`` [-].

    Returns
    -------
    float
        The mixed current before the limit [A].

    Raises
    ------
    ValueError
        If an input is neither ``i_min`` nor ``i_max``.
    """
    vertical_max = _is_i_max(i_vertical, "i_vertical", params)
    attitude_max = _is_i_max(i_attitude, "i_attitude", params)
    if vertical_max and attitude_max:
        return params.i_max  # rule (1)
    if not vertical_max and not attitude_max:
        return params.i_min  # rule (2)
    if vertical_max:
        return params.alpha * params.i_max  # rule (3)
    return params.i_min  # rule (4)


def limit_current(current: float, params: ControllerParams) -> float:
    """Limit a current to [i_min, i_max] (Fig. 4, "compared to the limited-boundary").

    Parameters
    ----------
    current : float
        Desired current [A].
    params : ControllerParams
        Supplies ``i_min`` and ``i_max`` [A].

    Returns
    -------
    float
        ``min(max(current, i_min), i_max)`` [A].
    """
    return min(max(current, params.i_min), params.i_max)


# --- the FMU's call ----------------------------------------------------------------------------

class _Lookup(NamedTuple):
    """What :func:`command_currents` needs of a :class:`ControllerParams`, computed once.

    ``ControllerParams`` builds it in ``__post_init__`` (as ``params._lookup``) with the spec
    functions themselves, so every current in it is the value those functions return; the
    tables are indexed by on/off decisions (False = 0, True = 1).
    """

    l_f: float  # [m]
    l_r: float  # [m]
    half_b_f: float  # b_f/2 [m]
    half_b_r: float  # b_r/2 [m]
    on_off: Tuple[float, float]  # (i_min, i_max): i_vertical of the on/off laws, i_attitude [A]
    passive: Quad  # PASSIVE i_vertical and i_cmd, params.passive_current at every corner [A]
    limited: Tuple[float, float]  # limit(i_min), limit(i_max): SKYHOOK, GROUNDHOOK i_cmd [A]
    combined: Tuple[Tuple[float, float], ...]  # [vertical on][attitude on]: limit(mix) [A]
    hybrid: Tuple[Tuple[float, float], ...]  # [sky on][ground on]: hybrid i_vertical [A]
    hybrid_limited: Tuple[Tuple[float, float], ...]  # [sky on][ground on]: limit(hybrid) [A]

    @classmethod
    def of(cls, params: ControllerParams) -> "_Lookup":
        on_off = (params.i_min, params.i_max)
        i_passive = params.passive_current
        hybrid = tuple(tuple(_hybrid_value(sky, ground, params) for ground in (False, True))
                       for sky in (False, True))
        return cls(
            l_f=params.l_f,
            l_r=params.l_r,
            half_b_f=0.5 * params.b_f,
            half_b_r=0.5 * params.b_r,
            on_off=on_off,
            passive=(i_passive, i_passive, i_passive, i_passive),
            limited=tuple(limit_current(i, params) for i in on_off),
            combined=tuple(tuple(limit_current(mix_currents(i_vertical, i_attitude, params), params)
                                 for i_attitude in on_off) for i_vertical in on_off),
            hybrid=hybrid,
            hybrid_limited=tuple(tuple(limit_current(i, params) for i in row) for row in hybrid),
        )


_PASSIVE, _SKYHOOK, _COMBINED, _GROUNDHOOK = (
    Strategy.PASSIVE, Strategy.SKYHOOK, Strategy.COMBINED, Strategy.GROUNDHOOK)


def command_currents(strategy, params: ControllerParams, theta: float, phi: float,
                     zdot_s: Sequence[float], zdot_us: Sequence[float],
                     v: Sequence[float]) -> Tuple[Quad, Quad, Quad]:
    """Coil currents of the four dampers for one sample.

    ==========  =========================  ===================================================
    strategy    i_vertical                 i_cmd
    ==========  =========================  ===================================================
    PASSIVE     ``params.passive_current`` i_vertical
    SKYHOOK     skyhook, eq. (12)          limit(i_vertical)
    COMBINED    skyhook, eq. (12)          limit(mix(i_vertical, i_attitude)), rules (1)-(4)
    GROUNDHOOK  groundhook                 limit(i_vertical)
    HYBRID      hybrid skyhook-groundhook  limit(i_vertical)
    ==========  =========================  ===================================================

    ``i_attitude`` is eq. (13) for every strategy: it only enters ``i_cmd`` for COMBINED, and is
    returned for the others so that analysts can see what the attitude rule would have asked.

    Implementation. The FMU calls this once per sample (1 kHz), so it is written for speed; the
    per-corner functions above (:func:`skyhook_current`, :func:`groundhook_current`,
    :func:`hybrid_current`, :func:`attitude_current`, :func:`mix_currents`,
    :func:`limit_current`) are its specification, and the unit tests check that it returns
    exactly what they return composed by hand, for every strategy. It gives the same result bit
    for bit (the same floating-point operations and decisions), because:

    - the vertical decisions are the spec's expressions, written out per corner: eq. (12)
      ``zdot_s*(zdot_s - zdot_us) >= 0`` and the groundhook's
      ``-zdot_us*(zdot_s - zdot_us) >= 0``;
    - the attitude decisions are the branch table of eq. (13) (:func:`_eq13_compression`) at
      each corner's mirrored angles (see :func:`attitude_current`), with the sign tests and the
      arcs computed once for the four corners. Negation is exact in IEEE 754, so the mirrored
      arcs are ``|l*(-theta)| == |l*theta|`` and ``(b/2)*(-phi) == -((b/2)*phi)`` bit for bit,
      and a mirrored angle is < 0 exactly when the angle is > 0. For angles that are not NaN
      exactly one of ``< 0`` and ``>= 0`` holds, so with the corner's mirrored pitch and roll
      and its roll arc ``r = (b/2)*roll`` the table reads

      =====  =====  ============================================
      pitch  roll   compression (else tension)
      =====  =====  ============================================
      < 0    < 0    always
      < 0    >= 0   ``|l*theta| >= r``
      >= 0   >= 0   never
      >= 0   < 0    ``|l*theta| < |r|``, where ``|r| == -r``
      =====  =====  ============================================

      (``not x >= y`` is ``x < y`` without NaN). With a NaN angle no sign test holds, so every
      corner takes the table's last branch, where ``not NaN >= ...`` means compression;
    - the currents are looked up in ``params._lookup`` (:class:`_Lookup`), which
      :class:`ControllerParams` computes once with :func:`mix_currents`,
      :func:`limit_current` and the hybrid formula, instead of once per sample. Mixing reduces
      to a table of the two decisions because rules (1)-(4) only ever see the vertical
      (skyhook) and attitude currents exactly i_min or i_max: ``mix_currents`` compares the
      currents with i_max and i_min to recover those decisions, and its ValueError cannot
      occur here;
    - ``strategy`` is converted to a :class:`Strategy` only if it is not one already, and the
      angles and rates to Python floats (exact), so that numpy scalars and arrays are taken.

    Parameters
    ----------
    strategy : Strategy or int
        Strategy code (see :class:`Strategy`); usually ``params.strategy`` or the FMU's Integer
        parameter.
    params : ControllerParams
        Currents [A], alpha, gamma [-], geometry [m].
    theta : float
        Pitch angle, > 0 nose up [rad].
    phi : float
        Roll angle, > 0 left side up [rad].
    zdot_s : sequence of 4 float
        Body vertical velocities at the corners FL, FR, RL, RR [m/s].
    zdot_us : sequence of 4 float
        Wheel vertical velocities FL, FR, RL, RR [m/s].
    v : sequence of 4 float
        Suspension deflection rates FL, FR, RL, RR, < 0 compressing [m/s].

    Returns
    -------
    i_cmd : tuple of 4 float
        Commanded currents, in [i_min, i_max] [A].
    i_vertical : tuple of 4 float
        Vertical-controller currents [A].
    i_attitude : tuple of 4 float
        Attitude-controller currents, eq. (13) [A].

    Raises
    ------
    ValueError
        If ``strategy`` is not a valid code.
    """
    if strategy.__class__ is not Strategy:
        strategy = _as_strategy(strategy)
    (l_f, l_r, half_b_f, half_b_r, on_off, passive, limited, combined, hybrid,
     hybrid_limited) = params._lookup
    # Python floats, so that every decision below is a bool that indexes the lookup tables
    # (a numpy.float64 angle or rate would give numpy.bool, which a tuple refuses); exact
    theta, phi = float(theta), float(phi)

    # eq. (13): the branch of each corner (True: compression), see _eq13_compression
    pitch_f, pitch_r = abs(l_f * theta), abs(l_r * theta)
    roll_f, roll_r = half_b_f * phi, half_b_r * phi
    if theta != theta or phi != phi:  # NaN: no sign test holds, the last branch is taken
        c0 = c1 = c2 = c3 = True
    else:
        front, rear = theta < 0.0, theta > 0.0  # the corner's (mirrored) pitch angle is < 0
        left, right = phi < 0.0, phi > 0.0  # the corner's (mirrored) roll angle is < 0
        c0 = (left or pitch_f >= roll_f) if front else (left and pitch_f < -roll_f)
        c1 = (right or pitch_f >= -roll_f) if front else (right and pitch_f < roll_f)
        c2 = (left or pitch_r >= roll_r) if rear else (left and pitch_r < -roll_r)
        c3 = (right or pitch_r >= -roll_r) if rear else (right and pitch_r < roll_r)
    v0, v1, v2, v3 = float(v[0]), float(v[1]), float(v[2]), float(v[3])
    a0 = v0 < 0.0 if c0 else v0 >= 0.0
    a1 = v1 < 0.0 if c1 else v1 >= 0.0
    a2 = v2 < 0.0 if c2 else v2 >= 0.0
    a3 = v3 < 0.0 if c3 else v3 >= 0.0
    i_attitude = (on_off[a0], on_off[a1], on_off[a2], on_off[a3])
    if strategy is _PASSIVE:
        return passive, passive, i_attitude

    s0, s1, s2, s3 = float(zdot_s[0]), float(zdot_s[1]), float(zdot_s[2]), float(zdot_s[3])
    u0, u1, u2, u3 = float(zdot_us[0]), float(zdot_us[1]), float(zdot_us[2]), float(zdot_us[3])
    if strategy is _SKYHOOK or strategy is _COMBINED:
        # eq. (12), _skyhook_on
        d0 = s0 * (s0 - u0) >= 0.0
        d1 = s1 * (s1 - u1) >= 0.0
        d2 = s2 * (s2 - u2) >= 0.0
        d3 = s3 * (s3 - u3) >= 0.0
        i_vertical = (on_off[d0], on_off[d1], on_off[d2], on_off[d3])
        if strategy is _COMBINED:  # limit(mix(i_vertical, i_attitude)), rules (1)-(4)
            return ((combined[d0][a0], combined[d1][a1], combined[d2][a2], combined[d3][a3]),
                    i_vertical, i_attitude)
        return (limited[d0], limited[d1], limited[d2], limited[d3]), i_vertical, i_attitude
    if strategy is _GROUNDHOOK:
        # _groundhook_on
        d0 = -u0 * (s0 - u0) >= 0.0
        d1 = -u1 * (s1 - u1) >= 0.0
        d2 = -u2 * (s2 - u2) >= 0.0
        d3 = -u3 * (s3 - u3) >= 0.0
        return ((limited[d0], limited[d1], limited[d2], limited[d3]),
                (on_off[d0], on_off[d1], on_off[d2], on_off[d3]), i_attitude)
    # Strategy.HYBRID: both decisions, _skyhook_on and _groundhook_on
    r0, r1, r2, r3 = s0 - u0, s1 - u1, s2 - u2, s3 - u3
    k0, k1, k2, k3 = s0 * r0 >= 0.0, s1 * r1 >= 0.0, s2 * r2 >= 0.0, s3 * r3 >= 0.0
    g0, g1, g2, g3 = -u0 * r0 >= 0.0, -u1 * r1 >= 0.0, -u2 * r2 >= 0.0, -u3 * r3 >= 0.0
    return ((hybrid_limited[k0][g0], hybrid_limited[k1][g1], hybrid_limited[k2][g2],
             hybrid_limited[k3][g3]),
            (hybrid[k0][g0], hybrid[k1][g1], hybrid[k2][g2], hybrid[k3][g3]), i_attitude)
