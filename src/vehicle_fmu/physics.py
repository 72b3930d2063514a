"""Linear 7-DOF full-vehicle model of the paper, eqs. (1)-(5). No FMI code here.

Sign conventions (the ones eqs. (2), (3) and (13) force together)
------------------------------------------------------------------
- Vertical displacements positive **up**, measured from the static equilibrium under
  gravity (gravity is balanced by the spring preload; :func:`static_equilibrium` gives it).
- ``theta`` > 0 is **nose up** (pitch), ``phi`` > 0 is **left side up** (roll).
- Corners in the order FL, FR, RL, RR (the paper's i = 1, 2, 3, 4: left front, right
  front, left rear, right rear). Corner body heave
  ``z_s_i = z_g + a_i*theta + s_i*phi`` with ``a = (l_f, l_f, -l_r, -l_r)`` and
  ``s = (+b_f/2, -b_f/2, +b_r/2, -b_r/2)``.
- Suspension deflection ``x_i = z_s_i - z_us_i``, positive in **extension**; its rate
  ``v_i``; ``v < 0`` is compressing.
- Damper force ``F_MR_i`` positive in extension: it acts **down on the body and up on
  the wheel**, as in eqs. (1) and (4). The passive force of eq. (5) is
  ``F_s_i = -k_s_i*x_i - c_s*v_i`` (positive up on the body).
- Dynamic tyre load ``F_t_i = k_t_i*(z_r_i - z_us_i)``, positive when the tyre is
  compressed more than at rest (the change of the wheel's contact force).

State vector ``x = [q, dq/dt]`` with ``q = [z_g, theta, phi, z_us_FL, z_us_FR, z_us_RL,
z_us_RR]``; input vector ``u = [z_r_FL, z_r_FR, z_r_RL, z_r_RR, F_MR_FL, ..., F_MR_RR]``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

CORNERS = ("FL", "FR", "RL", "RR")
DOF_NAMES = ("z_g", "theta", "phi", "z_us_FL", "z_us_FR", "z_us_RL", "z_us_RR")
N_DOF = 7
N_STATE = 14
N_INPUT = 8


@dataclass(frozen=True)
class VehicleParams:
    """Full-vehicle parameters. Default preset: the paper's Sec. II.C, mid-size vehicle.

    Every field is validated in ``__post_init__``; a violation raises ``ValueError``
    naming the field, the allowed range and the value.
    """

    sprung_mass: float = 2042.3  # body mass M [kg]
    pitch_inertia: float = 3761.5  # I_y [kg*m^2]
    roll_inertia: float = 955.0  # I_x [kg*m^2]
    unsprung_mass_front: float = 173.2  # m_1 = m_2 [kg]
    unsprung_mass_rear: float = 193.9  # m_3 = m_4 [kg]
    cg_to_front_axle: float = 1.2496  # l_f [m]
    cg_to_rear_axle: float = 1.4984  # l_r [m]
    track_front: float = 1.615  # b_f, front track width (the paper says "wheelbase") [m]
    track_rear: float = 1.61  # b_r, rear track width [m]
    spring_stiffness_front: float = 35940.0  # k_s1 = k_s2 [N/m]
    spring_stiffness_rear: float = 26685.0  # k_s3 = k_s4 [N/m]
    tyre_stiffness_front: float = 278000.0  # k_t1 = k_t2 [N/m]
    tyre_stiffness_rear: float = 278000.0  # k_t3 = k_t4 [N/m]
    passive_damping: float = 1800.0  # c_s of eq. (5), per corner; 0 when MR dampers carry it [N*s/m]
    gravity: float = 9.81  # for the static wheel loads only [m/s^2]

    # (field, lower bound, strict, upper bound, unit)
    _BOUNDS = {
        "sprung_mass": (0.0, True, 1e5, "kg"),
        "pitch_inertia": (0.0, True, 1e6, "kg*m^2"),
        "roll_inertia": (0.0, True, 1e6, "kg*m^2"),
        "unsprung_mass_front": (0.0, True, 1e4, "kg"),
        "unsprung_mass_rear": (0.0, True, 1e4, "kg"),
        "cg_to_front_axle": (0.0, True, 10.0, "m"),
        "cg_to_rear_axle": (0.0, True, 10.0, "m"),
        "track_front": (0.0, True, 5.0, "m"),
        "track_rear": (0.0, True, 5.0, "m"),
        "spring_stiffness_front": (0.0, True, 1e8, "N/m"),
        "spring_stiffness_rear": (0.0, True, 1e8, "N/m"),
        "tyre_stiffness_front": (0.0, True, 1e9, "N/m"),
        "tyre_stiffness_rear": (0.0, True, 1e9, "N/m"),
        "passive_damping": (0.0, False, 1e6, "N*s/m"),
        "gravity": (0.0, False, 100.0, "m/s^2"),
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

    @property
    def wheelbase(self) -> float:
        """l_f + l_r [m]."""
        return self.cg_to_front_axle + self.cg_to_rear_axle


def bounds(name: str) -> tuple:
    """(min, max, unit) of a :class:`VehicleParams` field, for the FMU's model description.

    FMI's min is inclusive; a strict lower bound ``x > lo`` is declared as the next double
    above ``lo`` (5e-324 for ``> 0``), which is the same set of values: the declared range
    is exactly the one :meth:`VehicleParams.__post_init__` enforces."""
    lo, strict, hi, unit = VehicleParams._BOUNDS[name]
    return (math.nextafter(lo, math.inf) if strict else lo), hi, unit


def corner_geometry(p: VehicleParams) -> np.ndarray:
    """T (4 x 3): corner body heave [z_s_i] = T [z_g, theta, phi] (sign conventions above)."""
    lf, lr, bf, br = p.cg_to_front_axle, p.cg_to_rear_axle, p.track_front, p.track_rear
    return np.array([
        [1.0, lf, +bf / 2],
        [1.0, lf, -bf / 2],
        [1.0, -lr, +br / 2],
        [1.0, -lr, -br / 2],
    ])


def _corner_values(front: float, rear: float) -> np.ndarray:
    return np.array([front, front, rear, rear])


def system_matrices(p: VehicleParams):
    """Mass, damping and stiffness matrices and the input matrix of the 7-DOF model.

    ``M q'' + C q' + K q = B u`` with ``u = [z_r (4), F_MR (4)]``; this is eqs. (1)-(5)
    with ``F_s_i`` of eq. (5) substituted. Returns ``(M, C, K, B, G)`` where ``G`` (4 x 7)
    maps ``q`` to the suspension deflections ``x = G q``.
    """
    T = corner_geometry(p)
    G = np.hstack([T, -np.eye(4)])  # x_i = z_s_i - z_us_i
    ks = _corner_values(p.spring_stiffness_front, p.spring_stiffness_rear)
    kt = _corner_values(p.tyre_stiffness_front, p.tyre_stiffness_rear)
    mu = _corner_values(p.unsprung_mass_front, p.unsprung_mass_rear)
    cs = np.full(4, p.passive_damping)
    M = np.diag(np.concatenate([[p.sprung_mass, p.pitch_inertia, p.roll_inertia], mu]))
    K = G.T @ np.diag(ks) @ G  # suspension springs, eq. (5)
    K[3:, 3:] += np.diag(kt)  # tyres, eq. (4)
    C = G.T @ np.diag(cs) @ G  # passive dampers, eq. (5)
    B = np.zeros((N_DOF, N_INPUT))
    B[3:, :4] = np.diag(kt)  # road through the tyre, eq. (4)
    B[:, 4:] = -G.T  # F_MR: down on the body (eqs. 1-3), up on the wheel (eq. 4)
    return M, C, K, B, G


def state_space(p: VehicleParams):
    """Continuous-time ``(A, B)`` of ``x' = A x + B u`` (14 states, 8 inputs)."""
    M, C, K, Bq, _ = system_matrices(p)
    Minv = np.diag(1.0 / np.diag(M))
    A = np.zeros((N_STATE, N_STATE))
    A[:N_DOF, N_DOF:] = np.eye(N_DOF)
    A[N_DOF:, :N_DOF] = -Minv @ K
    A[N_DOF:, N_DOF:] = -Minv @ C
    B = np.zeros((N_STATE, N_INPUT))
    B[N_DOF:, :] = Minv @ Bq
    return A, B


# ---------------------------------------------------------------------------------
# Outputs
# ---------------------------------------------------------------------------------
BODY_OUTPUTS = ("z_g", "theta", "phi", "v_g", "omega_theta", "omega_phi",
                "a_g", "alpha_theta", "alpha_phi")
CORNER_OUTPUT_KINDS = ("z_s", "v_s", "a_s", "z_us", "v_us", "a_us",
                       "defl", "defl_rate", "tyre_load_dyn")
OUTPUT_NAMES = BODY_OUTPUTS + tuple(
    f"{kind}_{c}" for kind in CORNER_OUTPUT_KINDS for c in CORNERS
)


def output_matrices(p: VehicleParams):
    """``y = Cy x + Dy u`` for the outputs named in :data:`OUTPUT_NAMES`."""
    A, B = state_space(p)
    T = corner_geometry(p)
    _, _, _, _, G = system_matrices(p)
    kt = _corner_values(p.tyre_stiffness_front, p.tyre_stiffness_rear)
    n = len(OUTPUT_NAMES)
    Cy = np.zeros((n, N_STATE))
    Dy = np.zeros((n, N_INPUT))
    acc_x, acc_u = A[N_DOF:], B[N_DOF:]  # q'' = acc_x x + acc_u u
    pos = np.hstack([np.eye(N_DOF), np.zeros((N_DOF, N_DOF))])
    vel = np.hstack([np.zeros((N_DOF, N_DOF)), np.eye(N_DOF)])
    rows = {}
    body = np.hstack([np.eye(3), np.zeros((3, 4))])  # picks z_g, theta, phi out of q
    wheel = np.hstack([np.zeros((4, 3)), np.eye(4)])
    rows["body_pos"] = (body @ pos, np.zeros((3, N_INPUT)))
    rows["body_vel"] = (body @ vel, np.zeros((3, N_INPUT)))
    rows["body_acc"] = (body @ acc_x, body @ acc_u)
    rows["z_s"] = (T @ body @ pos, np.zeros((4, N_INPUT)))
    rows["v_s"] = (T @ body @ vel, np.zeros((4, N_INPUT)))
    rows["a_s"] = (T @ body @ acc_x, T @ body @ acc_u)
    rows["z_us"] = (wheel @ pos, np.zeros((4, N_INPUT)))
    rows["v_us"] = (wheel @ vel, np.zeros((4, N_INPUT)))
    rows["a_us"] = (wheel @ acc_x, wheel @ acc_u)
    rows["defl"] = (G @ pos, np.zeros((4, N_INPUT)))
    rows["defl_rate"] = (G @ vel, np.zeros((4, N_INPUT)))
    tyre_u = np.zeros((4, N_INPUT))
    tyre_u[:, :4] = np.diag(kt)
    rows["tyre_load_dyn"] = (-np.diag(kt) @ wheel @ pos, tyre_u)  # k_t (z_r - z_us)
    order = ["body_pos", "body_vel", "body_acc"] + list(CORNER_OUTPUT_KINDS)
    r = 0
    for key in order:
        cx, du = rows[key]
        Cy[r:r + cx.shape[0]] = cx
        Dy[r:r + cx.shape[0]] = du
        r += cx.shape[0]
    assert r == n
    return Cy, Dy


# ---------------------------------------------------------------------------------
# Exact zero-order-hold discretisation
# ---------------------------------------------------------------------------------
_PADE13 = (64764752532480000.0, 32382376266240000.0, 7771770303897600.0,
           1187353796428800.0, 129060195264000.0, 10559470521600.0, 670442572800.0,
           33522128640.0, 1323241920.0, 40840800.0, 960960.0, 16380.0, 182.0, 1.0)


def expm(a: np.ndarray) -> np.ndarray:
    """Matrix exponential by scaling and squaring with the [13/13] Pade approximant.

    Higham, "The scaling and squaring method for the matrix exponential revisited",
    SIAM J. Matrix Anal. Appl. 26(4), 2005, Algorithm 2.3 (the degree-13 branch only).
    numpy only, so that the FMU needs no scipy at run time; tested against scipy.
    """
    a = np.asarray(a, dtype=float)
    norm = np.linalg.norm(a, 1)
    theta13 = 5.371920351148152
    s = max(0, int(math.ceil(math.log2(norm / theta13)))) if norm > theta13 else 0
    a = a / (2.0 ** s)
    b = _PADE13
    ident = np.eye(a.shape[0])
    a2 = a @ a
    a4 = a2 @ a2
    a6 = a2 @ a4
    u = a @ (a6 @ (b[13] * a6 + b[11] * a4 + b[9] * a2)
             + b[7] * a6 + b[5] * a4 + b[3] * a2 + b[1] * ident)
    v = a6 @ (b[12] * a6 + b[10] * a4 + b[8] * a2) + b[6] * a6 + b[4] * a4 + b[2] * a2 \
        + b[0] * ident
    r = np.linalg.solve(v - u, v + u)
    for _ in range(s):
        r = r @ r
    return r


def discretize_zoh(A: np.ndarray, B: np.ndarray, h: float):
    """Exact discretisation for inputs held constant over a step of ``h`` [s].

    ``x[k+1] = Phi x[k] + Gamma u[k]`` with ``Phi = e^{A h}`` and
    ``Gamma = int_0^h e^{A s} ds B``, both read off ``exp([[A, B], [0, 0]] h)``.
    """
    if not (isinstance(h, (int, float)) and math.isfinite(h) and h > 0):
        raise ValueError(f"step size must be > 0 s and finite but was {h}")
    n, m = B.shape
    big = np.zeros((n + m, n + m))
    big[:n, :n] = A
    big[:n, n:] = B
    scaled = big * h
    # a plant so stiff for this step that [[A, B], [0, 0]] h needs more than 50 squarings
    # (sprung_mass = 1e-300, say) has no meaningful exponential: both twins refuse it, with
    # the same words (vehicle_plant.c), rather than return what rounding makes of it
    norm = float(np.max(np.sum(np.abs(scaled), axis=0)))
    e = expm(scaled) if norm <= EXPM_NORM_LIMIT else scaled * np.nan
    if not np.all(np.isfinite(e)):
        raise ValueError(f"cannot discretise the plant for the step size {h!r} s: the matrix "
                         "exponential of [[A, B], [0, 0]] h is not finite, or the 1-norm of "
                         "that matrix is above 6.05e+15 (check the parameters)")
    return e[:n, :n].copy(), e[:n, n:].copy()


#: The largest 1-norm of [[A, B], [0, 0]] h whose exponential is taken: theta_13 * 2**50
#: (Higham's scaling and squaring then squares at most 50 times)
EXPM_NORM_LIMIT = 5.371920351148152 * 2.0 ** 50


class PlantModel:
    """The discretised plant: state, held inputs, outputs. The FMU wraps one of these.

    ``step(h)`` advances the state exactly for the inputs held over ``[t, t+h]``. The
    ``(Phi, Gamma)`` pair is computed once per distinct step size and cached.
    """

    def __init__(self, params: VehicleParams = VehicleParams()):
        self.params = params
        self.A, self.B = state_space(params)
        self.Cy, self.Dy = output_matrices(params)
        self.x = np.zeros(N_STATE)
        self.u = np.zeros(N_INPUT)
        self._cache: dict = {}

    def step(self, h: float) -> None:
        pair = self._cache.get(h)
        if pair is None:
            pair = discretize_zoh(self.A, self.B, h)
            if len(self._cache) > 64:  # a master with a variable step: keep memory bounded
                self._cache.clear()
            self._cache[h] = pair
        phi, gamma = pair
        self.x = phi @ self.x + gamma @ self.u

    def outputs(self) -> np.ndarray:
        return self.Cy @ self.x + self.Dy @ self.u


# ---------------------------------------------------------------------------------
# Static equilibrium and modal analysis
# ---------------------------------------------------------------------------------
def static_equilibrium(p: VehicleParams):
    """Static displacements under gravity and the static wheel loads.

    Solves ``K q0 = f_g`` with ``f_g = -g [M, 0, 0, m_1..m_4]`` (the centre of gravity is
    the origin of pitch and roll, so gravity gives no moment). Returns ``(q0 [m, rad],
    wheel_loads [N])``; the wheel loads are the tyre compression forces ``-k_t q0_us``,
    positive in compression, in corner order FL, FR, RL, RR.
    """
    M, _, K, _, _ = system_matrices(p)
    fg = -p.gravity * np.diag(M).copy()
    fg[1:3] = 0.0
    q0 = np.linalg.solve(K, fg)
    kt = _corner_values(p.tyre_stiffness_front, p.tyre_stiffness_rear)
    return q0, -kt * q0[3:]


@dataclass(frozen=True)
class Mode:
    frequency_hz: float  # undamped natural frequency [Hz]
    label: str
    shape: tuple  # mode shape over DOF_NAMES, normalised to unit largest |entry| [m or rad]
    energy_share: tuple  # share of the modal kinetic energy per DOF [-]


def modal_analysis(p: VehicleParams = VehicleParams()) -> list:
    """Undamped natural frequencies and mode shapes, ascending.

    Solves ``K phi = w^2 M phi``. Each mode is labelled by where its kinetic energy
    ``M_jj phi_j^2`` sits: body heave, pitch or roll, or the wheels, with the axle that
    dominates and whether its two wheels move in phase ("bounce") or in anti-phase
    ("tramp", the axle's twist mode).
    """
    M, _, K, _, _ = system_matrices(p)
    m_half = np.diag(1.0 / np.sqrt(np.diag(M)))
    w2, vec = np.linalg.eigh(m_half @ K @ m_half)
    shapes = m_half @ vec
    modes = []
    for k in np.argsort(w2):
        phi = shapes[:, k]
        energy = np.diag(M) * phi ** 2
        energy = energy / energy.sum()
        phi = phi / phi[np.argmax(np.abs(phi))]
        body = energy[:3].sum()
        if body >= 0.5:
            label = ("heave", "pitch", "roll")[int(np.argmax(energy[:3]))]
        else:
            front, rear = energy[3:5].sum(), energy[5:7].sum()
            axle, (left, right) = ("front", phi[3:5]) if front >= rear else ("rear", phi[5:7])
            kind = "bounce" if left * right > 0 else "tramp"
            label = f"{axle} wheel hop ({kind})"
        modes.append(Mode(float(np.sqrt(w2[k]) / (2 * np.pi)), label,
                          tuple(float(v) for v in phi), tuple(float(e) for e in energy)))
    return modes
