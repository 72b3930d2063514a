"""Unit tests of controller_fmu.control_laws (paper Sec. IV.A and IV.B)."""

import ast
import sys
from pathlib import Path

import numpy as np
import pytest

from controller_fmu import control_laws as cl
from controller_fmu.control_laws import (
    ControllerParams,
    Corner,
    Strategy,
    attitude_current,
    attitude_currents,
    command_currents,
    groundhook_current,
    hybrid_current,
    limit_current,
    mix_currents,
    passive_current,
    skyhook_current,
)

I_MIN, I_MAX = 0.1, 0.9  # distinct from 0 and 1 so that a wrong branch cannot pass by accident
P = ControllerParams(i_min=I_MIN, i_max=I_MAX)  # paper geometry (Sec. II.C)


# --- module hygiene -------------------------------------------------------------------------------

def test_imports_only_the_standard_library():
    # The module runs inside an FMU in other people's Pythons (brief): stdlib imports only.
    tree = ast.parse(Path(cl.__file__).read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            roots = [alias.name.split(".")[0] for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level > 0:
                continue  # relative import inside controller_fmu
            roots = [node.module.split(".")[0]]
        else:
            continue
        for root in roots:
            assert root in sys.stdlib_module_names or root == "__future__", root


# --- parameters -----------------------------------------------------------------------------------

def test_strategy_codes_are_stable():
    # Fixed by the brief for the FMU's Integer parameter.
    assert [(s.name, int(s)) for s in Strategy] == [
        ("PASSIVE", 0), ("SKYHOOK", 1), ("COMBINED", 2), ("GROUNDHOOK", 3), ("HYBRID", 4)]
    assert [int(c) for c in (Corner.FL, Corner.FR, Corner.RL, Corner.RR)] == [0, 1, 2, 3]


def test_defaults():
    p = ControllerParams()
    assert p.alpha == 0.75  # paper Sec. IV.B: "alpha is adopted as 0.75"
    assert (p.l_f, p.l_r, p.b_f, p.b_r) == (1.2496, 1.4984, 1.615, 1.61)  # paper Sec. II.C
    assert (p.i_min, p.i_max) == (0.0, 1.0)  # tested current range, paper Sec. III
    assert p.strategy is Strategy.COMBINED  # the paper's proposed controller
    assert p.gamma == 0.5  # brief
    assert p.i_passive is None and p.passive_current == 0.0  # brief: None -> i_min


def test_strategy_given_as_int_code():
    assert ControllerParams(strategy=4).strategy is Strategy.HYBRID


@pytest.mark.parametrize("kwargs, message", [
    (dict(alpha=1.5), r"alpha must be in \[0, 1\] but was 1\.5"),
    (dict(alpha=-0.1), r"alpha must be in \[0, 1\] but was -0\.1"),
    (dict(alpha=float("nan")), r"alpha must be in \[0, 1\] but was nan"),
    (dict(i_min=-0.1), r"i_min must be finite and >= 0 A but was -0\.1"),
    (dict(i_min=0.5, i_max=0.5), r"i_max must be finite and > i_min \(0\.5 A\) but was 0\.5"),
    (dict(i_max=float("inf")), r"i_max must be finite and > i_min \(0\.0 A\) but was inf"),
    (dict(i_min=0.2, i_passive=0.1),
     r"i_passive must be in \[i_min, i_max\] = \[0\.2, 1\.0\] A but was 0\.1"),
    (dict(i_passive=1.2), r"i_passive must be in \[i_min, i_max\] = \[0\.0, 1\.0\] A but was 1\.2"),
    (dict(gamma=1.2), r"gamma must be in \[0, 1\] but was 1\.2"),
    (dict(gamma=-0.1), r"gamma must be in \[0, 1\] but was -0\.1"),
    (dict(l_f=0.0), r"l_f must be finite and > 0 m but was 0\.0"),
    (dict(l_r=-1.0), r"l_r must be finite and > 0 m but was -1\.0"),
    (dict(b_f=float("nan")), r"b_f must be finite and > 0 m but was nan"),
    (dict(b_r=0.0), r"b_r must be finite and > 0 m but was 0\.0"),
    (dict(strategy=7), r"strategy must be one of 0 \(PASSIVE\), 1 \(SKYHOOK\), 2 \(COMBINED\), "
                       r"3 \(GROUNDHOOK\), 4 \(HYBRID\) but was 7"),
    (dict(strategy="combined"), r"strategy must be one of .* but was 'combined'"),
    (dict(strategy=1.5), r"strategy must be one of .* but was 1\.5"),
])
def test_validation_messages(kwargs, message):
    with pytest.raises(ValueError, match=message):
        ControllerParams(**kwargs)


# --- vertical controllers -------------------------------------------------------------------------

# (zdot_s [m/s], zdot_us [m/s], skyhook on, groundhook on), worked by hand from
# sky:    zdot_s*(zdot_s - zdot_us) >= 0      (eq. 12)
# ground: -zdot_us*(zdot_s - zdot_us) >= 0     (brief; Ahmadian's on/off groundhook)
TRUTH = [
    (0.2, -0.1, True, True),    # r = 0.3:  sky 0.06 >= 0,  ground 0.03 >= 0
    (0.2, 0.4, False, True),    # r = -0.2: sky -0.04 < 0,  ground 0.08 >= 0
    (0.2, 0.1, True, False),    # r = 0.1:  sky 0.02 >= 0,  ground -0.01 < 0
    (-0.2, -0.4, False, True),  # r = 0.2:  sky -0.04 < 0,  ground 0.08 >= 0
    (-0.2, -0.1, True, False),  # r = -0.1: sky 0.02 >= 0,  ground -0.01 < 0
    (-0.2, 0.3, True, True),    # r = -0.5: sky 0.1 >= 0,   ground 0.15 >= 0
    (0.0, 0.3, True, True),     # r = -0.3: sky 0 >= 0 (boundary), ground 0.09 >= 0
    (0.3, 0.0, True, True),     # r = 0.3:  sky 0.09 >= 0,  ground 0 >= 0 (boundary)
    (0.25, 0.25, True, True),   # r = 0: both products 0 >= 0 (boundary)
]


@pytest.mark.parametrize("zs, zus, sky, ground", TRUTH)
def test_skyhook_truth_table(zs, zus, sky, ground):
    assert skyhook_current(zs, zus, P) == (I_MAX if sky else I_MIN)


@pytest.mark.parametrize("zs, zus, sky, ground", TRUTH)
def test_groundhook_truth_table(zs, zus, sky, ground):
    assert groundhook_current(zs, zus, P) == (I_MAX if ground else I_MIN)


@pytest.mark.parametrize("zs, zus, sky, ground", TRUTH)
def test_hybrid_truth_table(zs, zus, sky, ground):
    p = ControllerParams(i_min=I_MIN, i_max=I_MAX, gamma=0.3)
    # brief: I = I_min + (I_max - I_min)*(gamma*sky_on + (1 - gamma)*ground_on)
    expected = {(True, True): 0.9, (True, False): 0.1 + 0.8 * 0.3,
                (False, True): 0.1 + 0.8 * 0.7}[(sky, ground)]
    assert hybrid_current(zs, zus, p) == pytest.approx(expected, abs=1e-15)


def test_hybrid_limits_are_skyhook_and_groundhook():
    # gamma = 1 is skyhook and gamma = 0 groundhook, by the hybrid formula (brief).
    rng = np.random.default_rng(1)
    sky = ControllerParams(i_min=I_MIN, i_max=I_MAX, gamma=1.0)
    ground = ControllerParams(i_min=I_MIN, i_max=I_MAX, gamma=0.0)
    for zs, zus in rng.uniform(-1.0, 1.0, size=(2000, 2)):
        assert hybrid_current(zs, zus, sky) == skyhook_current(zs, zus, P)
        assert hybrid_current(zs, zus, ground) == groundhook_current(zs, zus, P)


def test_skyhook_or_groundhook_is_always_on():
    # sky + ground product = (zdot_s - zdot_us)**2 >= 0, so both off is impossible (docstring).
    rng = np.random.default_rng(2)
    for zs, zus in rng.uniform(-1.0, 1.0, size=(2000, 2)):
        assert I_MAX in (skyhook_current(zs, zus, P), groundhook_current(zs, zus, P))


def test_passive_current():
    assert passive_current(P) == I_MIN  # default None -> i_min (brief)
    assert passive_current(ControllerParams(i_passive=0.4)) == 0.4


# --- attitude controller, eq. (13) ------------------------------------------------------------------

C, T = "compression", "tension"
FL, FR, RL, RR = Corner.FL, Corner.FR, Corner.RL, Corner.RR
# Hand-worked arcs with the paper geometry (Sec. II.C):
#   l_f*0.01 = 0.012496     b_f/2*0.002 = 0.8075*0.002 = 0.001615    b_f/2*0.02 = 0.01615
#   l_r*0.01 = 0.014984     b_r/2*0.002 = 0.805*0.002  = 0.00161     b_r/2*0.02 = 0.0161
# theta > 0 nose up (front up, rear down); phi > 0 left side up (left up, right down).
EQ13_CASES = [
    # FL, the printed table
    (FL, -0.01, -0.002, C),  # theta<0, phi<0 branch: nose down and left down
    (FL, -0.01, +0.002, C),  # theta<0, phi>=0: |l_f*theta| = 0.012496 >= b_f/2*phi = 0.001615
    (FL, -0.01, +0.02, T),   # theta<0, phi>=0: 0.012496 < b_f/2*phi = 0.01615
    (FL, +0.01, +0.002, T),  # theta>=0, phi>=0 branch: nose up and left up
    (FL, +0.01, -0.002, T),  # theta>=0, phi<0: 0.012496 >= |b_f/2*phi| = 0.001615
    (FL, +0.01, -0.02, C),   # theta>=0, phi<0: 0.012496 < |b_f/2*phi| = 0.01615
    (FL, 0.0, 0.0, T),       # theta>=0, phi>=0 branch
    (FL, -0.01, 0.0, C),     # theta<0, phi>=0: 0.012496 >= 0
    (FL, 0.0, -0.002, C),    # theta>=0, phi<0: 0 < 0.001615
    # FR: roll sign mirrored (right side goes down when phi > 0)
    (FR, -0.01, +0.002, C),  # nose down and right down
    (FR, -0.01, -0.002, C),  # right up by 0.001615 < nose down by 0.012496
    (FR, -0.01, -0.02, T),   # right up by 0.01615 > nose down by 0.012496
    (FR, +0.01, -0.002, T),  # nose up and right up
    (FR, +0.01, +0.002, T),  # right down by 0.001615 < nose up by 0.012496
    (FR, +0.01, +0.02, C),   # right down by 0.01615 > nose up by 0.012496
    (FR, 0.0, 0.0, T),       # mirrored angles (0, -0): ">= 0" branch
    (FR, 0.0, +0.002, C),    # right down by 0.001615, no pitch
    # RL: pitch sign mirrored (rear goes down when theta > 0), rear geometry
    (RL, +0.01, -0.002, C),  # nose up (rear down) and left down
    (RL, +0.01, +0.002, C),  # left up by 0.00161 < rear down by 0.014984
    (RL, +0.01, +0.02, T),   # left up by 0.0161 > rear down by 0.014984
    (RL, -0.01, +0.002, T),  # nose down (rear up) and left up
    (RL, -0.01, -0.002, T),  # left down by 0.00161 < rear up by 0.014984
    (RL, -0.01, -0.02, C),   # left down by 0.0161 > rear up by 0.014984
    (RL, 0.0, 0.0, T),       # mirrored angles (-0, 0): ">= 0" branch
    (RL, +0.01, 0.0, C),     # rear down by 0.014984, no roll
    # RR: both mirrored, rear geometry
    (RR, +0.01, +0.002, C),  # nose up (rear down) and right down
    (RR, +0.01, -0.002, C),  # right up by 0.00161 < rear down by 0.014984
    (RR, +0.01, -0.02, T),   # right up by 0.0161 > rear down by 0.014984
    (RR, -0.01, -0.002, T),  # nose down (rear up) and right up
    (RR, -0.01, +0.002, T),  # right down by 0.00161 < rear up by 0.014984
    (RR, -0.01, +0.02, C),   # right down by 0.0161 > rear up by 0.014984
    (RR, 0.0, 0.0, T),       # mirrored angles (-0, -0): ">= 0" branch
    (RR, -0.01, 0.0, T),     # rear up by 0.014984, no roll
]


@pytest.mark.parametrize("v", [-0.1, 0.0, 0.1])
@pytest.mark.parametrize("corner, theta, phi, state", EQ13_CASES)
def test_eq13_hand_worked(corner, theta, phi, state, v):
    # Eq. (13): in compression, v < 0 (keeps compressing) -> I_max, v >= 0 -> 0 (= I_min);
    # in tension, v < 0 (returns) -> I_min, v >= 0 (keeps extending) -> I_max.
    keeps_going = (v < 0.0) if state == C else (v >= 0.0)
    assert attitude_current(corner, theta, phi, v, P) == (I_MAX if keeps_going else I_MIN)


def test_eq13_last_branch_uses_the_typo_fix():
    # the paper's typo: the last branch needs |b_f/2*phi|. As printed, |l_f*theta| = 0.012496 >=
    # b_f/2*phi = -0.01615 would always hold and call this corner "tension" (I = 0 for v < 0).
    # With the fix, 0.012496 < 0.01615: the roll dominates, the corner is in compression.
    assert attitude_current(FL, 0.01, -0.02, -0.1, P) == I_MAX


def test_attitude_currents_is_attitude_current_per_corner():
    v = (-0.1, 0.1, -0.1, 0.1)
    assert attitude_currents(-0.01, 0.002, v, P) == tuple(
        attitude_current(k, -0.01, 0.002, v[k], P) for k in range(4))


def test_attitude_current_rejects_a_bad_corner():
    with pytest.raises(ValueError, match=r"corner must be one of 0 \(FL\), .* but was 4"):
        attitude_current(4, 0.0, 0.0, 0.0, P)


def _deflection_rule(params, theta, phi, v):
    """The second formulation (brief): d_i = a_i*theta + s_i*phi, I_max iff the corner keeps
    moving away from its original state: (d < 0 and v < 0) or (d >= 0 and v >= 0).
    Returns (on [n, 4] bool, d [n, 4], pitch arc a_i*theta [n, 4])."""
    a = np.array([params.l_f, params.l_f, -params.l_r, -params.l_r])
    s = np.array([params.b_f, -params.b_f, params.b_r, -params.b_r]) / 2
    pitch_arc = a * theta[:, None]
    d = pitch_arc + s * phi[:, None]
    vv = v[:, None] if v.ndim == 1 else v
    on = ((d < 0) & (vv < 0)) | ((d >= 0) & (vv >= 0))
    return on, d, pitch_arc


def _literal(params, theta, phi, v):
    vv = v if v.ndim == 2 else np.repeat(v[:, None], 4, axis=1)
    return np.array([[c == params.i_max for c in attitude_currents(t, f, vi, params)]
                     for t, f, vi in zip(theta, phi, vv)])


def test_eq13_table_equals_deflection_rule_on_random_sample():
    rng = np.random.default_rng(13)
    n = 20000
    theta = rng.uniform(-0.05, 0.05, n)
    phi = rng.uniform(-0.05, 0.05, n)
    v = rng.uniform(-1.0, 1.0, (n, 4))
    for x in (theta, phi, v):  # exact zeros too: these boundaries must agree as well
        x[rng.random(x.shape) < 0.05] = 0.0
    on, d, _ = _deflection_rule(P, theta, phi, v)
    literal = _literal(P, theta, phi, v)
    # no ties of the arcs in a continuous sample (checked, so that agreement is the claim)
    assert not np.any((d == 0) & (theta[:, None] != 0))
    np.testing.assert_array_equal(literal, on)
    # every branch of the table was visited at every corner, with both signs of v
    for k in range(4):
        for compression in (True, False):
            for moving_down in (True, False):
                sel = ((d[:, k] < 0) == compression) & ((v[:, k] < 0) == moving_down)
                assert sel.sum() > 100


def test_eq13_table_and_deflection_rule_differ_only_on_documented_ties():
    # Dyadic geometry so that the arcs tie exactly on a grid of angles (k/64 rad):
    # FL/FR: 1.5*|theta| == 0.5*|phi| at (k_theta, k_phi) = (1, 3), (2, 6);
    # RL/RR: 1.25*|theta| == 0.75*|phi| at (3, 5).
    p = ControllerParams(i_min=I_MIN, i_max=I_MAX, l_f=1.5, l_r=1.25, b_f=1.0, b_r=1.5)
    k = np.arange(-6, 7) / 64.0
    theta, phi, v = (x.ravel() for x in np.meshgrid(k, k, [-1.0, 0.0, 1.0], indexing="ij"))
    on, d, pitch_arc = _deflection_rule(p, theta, phi, v)
    literal = _literal(p, theta, phi, v)
    # documented in attitude_current: they differ iff d_i == 0 with a_i*theta < 0 (the pitch
    # arc pushes the corner down and an equal roll arc lifts it): the table calls it compression
    documented = (d == 0) & (pitch_arc < 0)
    np.testing.assert_array_equal(literal != on, documented)
    assert documented.any(axis=0).all()  # the ties do occur at each corner
    # and on those ties the table applies the compression rule (I_max iff v < 0)
    np.testing.assert_array_equal(literal[documented],
                                  np.broadcast_to(v[:, None] < 0, literal.shape)[documented])


# --- mixing and limit ------------------------------------------------------------------------------

@pytest.mark.parametrize("vertical, attitude, expected, rule", [
    (I_MAX, I_MAX, I_MAX, "(1)"),
    (I_MIN, I_MIN, I_MIN, "(2)"),
    (I_MAX, I_MIN, 0.75 * I_MAX, "(3) alpha*I_max, alpha = 0.75 default"),
    (I_MIN, I_MAX, I_MIN, "(4)"),
])
def test_mixing_rules(vertical, attitude, expected, rule):
    # paper Sec. IV.B, rules (1)-(4)
    assert mix_currents(vertical, attitude, P) == expected, rule


def test_mixing_rule_3_uses_alpha():
    p = ControllerParams(alpha=0.4)
    assert mix_currents(1.0, 0.0, p) == 0.4  # rule (3): alpha*I_max with I_max = 1 A


def test_mixing_rejects_currents_that_are_not_on_off():
    with pytest.raises(ValueError,
                       match=r"i_vertical must be i_min \(0\.1 A\) or i_max \(0\.9 A\) but was 0\.5"):
        mix_currents(0.5, I_MAX, P)
    with pytest.raises(ValueError, match=r"i_attitude must be i_min .* but was 0\.3"):
        mix_currents(I_MAX, 0.3, P)


def test_limit_current():
    assert limit_current(1.5, P) == I_MAX
    assert limit_current(-1.0, P) == I_MIN
    assert limit_current(0.5, P) == 0.5


# --- command_currents ------------------------------------------------------------------------------

# Four corners chosen so that COMBINED exercises each mixing rule once (worked by hand above):
ZS = (0.2, 0.2, 0.2, -0.2)   # [m/s]
ZUS = (-0.1, 0.4, 0.1, -0.4)  # [m/s]: sky (on, off, on, off), ground (on, on, off, on), TRUTH
THETA, PHI = -0.01, 0.002     # nose down, pitch arcs dominate: front compressed, rear extended
V = (-0.1, 0.1, -0.1, 0.1)    # [m/s]
# attitude, eq. (13): FL compression & v<0 -> max; FR compression & v>=0 -> min;
#                     RL tension & v<0 -> min;     RR tension & v>=0 -> max
ATTITUDE = (I_MAX, I_MIN, I_MIN, I_MAX)
SKY = (I_MAX, I_MIN, I_MAX, I_MIN)
GROUND = (I_MAX, I_MAX, I_MIN, I_MAX)


def _params(**kw):
    return ControllerParams(i_min=I_MIN, i_max=I_MAX, gamma=0.3, i_passive=0.4, **kw)


def test_command_currents_combined():
    i_cmd, i_vert, i_att = command_currents(Strategy.COMBINED, _params(), THETA, PHI, ZS, ZUS, V)
    assert i_att == ATTITUDE and i_vert == SKY
    # rules (1) FL, (2) FR, (3) RL, (4) RR
    assert i_cmd == (I_MAX, I_MIN, 0.75 * I_MAX, I_MIN)


def test_command_currents_combined_limits_rule_3():
    # alpha*I_max = 0.2*0.9 = 0.18 < I_min = 0.3: the limit of Fig. 4 raises it to I_min
    p = ControllerParams(i_min=0.3, i_max=0.9, alpha=0.2)
    i_cmd, _, _ = command_currents(2, p, THETA, PHI, ZS, ZUS, V)
    assert i_cmd == (0.9, 0.3, 0.3, 0.3)


@pytest.mark.parametrize("strategy, vertical", [
    (Strategy.SKYHOOK, SKY),
    (Strategy.GROUNDHOOK, GROUND),
    # hybrid with gamma = 0.3: both on -> I_max; ground only -> 0.1 + 0.8*0.7;
    # sky only -> 0.1 + 0.8*0.3
    (Strategy.HYBRID, (I_MAX, 0.1 + 0.8 * 0.7, 0.1 + 0.8 * 0.3, 0.1 + 0.8 * 0.7)),
    (Strategy.PASSIVE, (0.4, 0.4, 0.4, 0.4)),  # i_passive
])
def test_command_currents_single_laws(strategy, vertical):
    for code in (strategy, int(strategy)):
        i_cmd, i_vert, i_att = command_currents(code, _params(), THETA, PHI, ZS, ZUS, V)
        assert i_vert == pytest.approx(vertical, abs=1e-15)
        assert i_cmd == i_vert
        assert i_att == ATTITUDE  # reported for analysts whatever the strategy
        assert all(type(x) is float for x in i_cmd + i_vert + i_att)


def test_command_currents_accepts_lists():
    out = command_currents(Strategy.COMBINED, _params(), THETA, PHI, list(ZS), list(ZUS), list(V))
    assert out == command_currents(Strategy.COMBINED, _params(), THETA, PHI, ZS, ZUS, V)


@pytest.mark.parametrize("strategy", list(Strategy))
def test_command_currents_accepts_numpy_scalars_and_arrays(strategy):
    # numpy.float64 angles and numpy arrays of rates (what a user's signals are) give the
    # spec composed by hand from plain floats (_by_hand), bit for bit, as Python floats
    p = _params()
    out = command_currents(strategy, p, np.float64(THETA), np.float64(PHI), np.array(ZS),
                           np.array(ZUS), np.array(V))
    want = _by_hand(strategy, p, THETA, PHI, ZS, ZUS, V)
    assert [_exact(o) for o in out] == [_exact(w) for w in want]
    assert all(type(x) is float for x in out[0] + out[1] + out[2])


def test_command_currents_rejects_a_bad_strategy():
    with pytest.raises(ValueError, match=r"strategy must be one of .* but was 9"):
        command_currents(9, _params(), THETA, PHI, ZS, ZUS, V)


# --- command_currents against the per-corner specification ------------------------------------------

def _exact(values):
    """Floats as hex strings: equal iff bit for bit equal (0.0 and -0.0 differ)."""
    return tuple(float(x).hex() for x in values)


def _by_hand(strategy, params, theta, phi, zs, zus, v):
    """command_currents composed from the per-corner spec functions (its docstring table)."""
    i_att = tuple(attitude_current(k, theta, phi, v[k], params) for k in range(4))
    if strategy == Strategy.PASSIVE:
        i_vert = (passive_current(params),) * 4
        return i_vert, i_vert, i_att
    law = {Strategy.SKYHOOK: skyhook_current, Strategy.COMBINED: skyhook_current,
           Strategy.GROUNDHOOK: groundhook_current, Strategy.HYBRID: hybrid_current}[strategy]
    i_vert = tuple(law(zs[k], zus[k], params) for k in range(4))
    if strategy == Strategy.COMBINED:
        desired = [mix_currents(i_vert[k], i_att[k], params) for k in range(4)]
    else:
        desired = i_vert
    return tuple(limit_current(i, params) for i in desired), i_vert, i_att


SPEC_PARAMS = [
    _params(),
    ControllerParams(),  # paper defaults, i_min = 0
    ControllerParams(i_min=0.3, i_max=0.9, alpha=0.2, gamma=0.8),  # rule (3) below i_min: limit
    ControllerParams(i_min=-0.0, i_max=2.0, alpha=0.6, gamma=0.0, i_passive=2.0),
    ControllerParams(gamma=1.0, l_f=1.5, l_r=1.25, b_f=1.0, b_r=1.5),  # dyadic: exact arc ties
]


@pytest.mark.parametrize("params", SPEC_PARAMS)
def test_command_currents_equals_the_per_corner_spec(params):
    # command_currents is a fast path (look-up tables, shared sign tests; see its docstring);
    # the per-corner functions are its specification. Every strategy, random inputs with
    # exact zeros of both signs, ties of the arcs and of the velocities, and non-finite values.
    rng = np.random.default_rng(42)
    special = [0.0, -0.0, np.inf, -np.inf, np.nan, 1e-310, -1e-310]
    grid = np.arange(-6, 7) / 64.0  # with the dyadic geometry, l*|theta| == b/2*|phi| occurs
    n = 3000
    angles = rng.uniform(-0.05, 0.05, (n, 2))
    tie = rng.random(n) < 0.2
    angles[tie] = rng.choice(grid, (tie.sum(), 2))
    velocities = rng.uniform(-1.0, 1.0, (n, 12))
    same = rng.random(n) < 0.1
    velocities[same, 4:8] = velocities[same, 0:4]  # zdot_s == zdot_us: r = 0
    for x in (angles, velocities):
        mask = rng.random(x.shape) < 0.05
        x[mask] = rng.choice(special, mask.sum())
    visited = set()
    for (theta, phi), vel in zip(angles.tolist(), velocities.tolist()):
        zs, zus, v = vel[0:4], vel[4:8], vel[8:12]
        for strategy in Strategy:
            got = command_currents(strategy, params, theta, phi, zs, zus, v)
            want = _by_hand(strategy, params, theta, phi, zs, zus, v)
            assert [_exact(x) for x in got] == [_exact(x) for x in want], \
                (strategy, theta, phi, zs, zus, v)
            assert all(type(x) is tuple and len(x) == 4 for x in got)
            visited.update((strategy, c) for c in set(got[0]))
    # every strategy produced more than one command (the lookups were all exercised)
    for strategy in Strategy:
        if strategy != Strategy.PASSIVE:
            assert len({c for s, c in visited if s == strategy}) >= 2, strategy


def test_lookup_tables_do_not_change_the_parameters_identity():
    # the derived tables are not a dataclass field: equality, hash and repr are the fields'
    import dataclasses
    p = ControllerParams(alpha=0.5)
    assert "_lookup" not in repr(p) and [f.name for f in dataclasses.fields(p)][0] == "strategy"
    assert p == ControllerParams(alpha=0.5) and hash(p) == hash(ControllerParams(alpha=0.5))
    q = dataclasses.replace(p, alpha=0.25, i_max=2.0)  # recomputed for the new values
    assert command_currents(Strategy.COMBINED, q, THETA, PHI, ZS, ZUS, V)[0] == (
        2.0, 0.0, 0.25 * 2.0, 0.0)
