/* suspension_controller.c: the combined vertical and attitude controller of
 * mr-suspension-cosim in C, the native twin of src/controller_fmu/suspension_controller.py
 * with its control laws src/controller_fmu/control_laws.py and its state observer
 * src/controller_fmu/observer.py (read those for the laws, the transfer functions and the
 * reasons). Same floating-point operations in the same order (compiled with
 * -ffp-contract=off), same decisions, same parameter checks and messages: the same outputs
 * bit for bit.
 *
 * Conventions (those of control_laws.py): corners in the order FL, FR, RL, RR; z up;
 * theta > 0 nose up; phi > 0 left side up; corner arms a = (l_f, l_f, -l_r, -l_r),
 * s = (b_f/2, -b_f/2, b_r/2, -b_r/2); deflection x = z_s - z_us (positive in extension),
 * v = dx/dt (< 0 compressing). Outputs in the Python twin's OUTPUT_NAMES order: I_cmd x4,
 * I_vertical x4, I_attitude x4, theta_used, phi_used, defl_rate_used x4.
 *
 * Sampling (suspension_controller.py): samples at t0 + k*sample_period, k = 0 taken at the
 * end of initialisation from the inputs as they stand; mr_model_do_step(t, h) takes every
 * sample in (t, t + h], last = floor((t + h - t0)/T + 1e-9), with the inputs held over the
 * step; the outputs are those of the last sample, held between samples. In initialisation
 * mode every mr_model_outputs call re-takes the t0 sample (parameters checked, filters
 * designed, observer reset), as the Python twin's _outputs/_initial_sample do, and
 * mr_model_exit_initialization takes it once more. The observer runs at every sample
 * whether or not its estimates are used; use_observer is read at every sample, everything
 * else is fixed when the t0 sample is taken.
 *
 * Decisions carried over from the Python twin:
 * - eq. (13)'s last branch compares |l*theta| with |b/2*phi| (the paper's b/2*phi, with
 *   phi < 0 there, is a typo: always true); the paper's I = 0 is I_min;
 * - the tie rule: on a tie of the arcs in the branch "mirrored pitch < 0, roll >= 0" the
 *   table's >= counts the corner as compression (the paper's table is the specification);
 * - a NaN angle makes no sign test hold, so every corner takes the table's last branch
 *   (compression); a NaN velocity makes an on/off test false (I_min);
 * - the currents are looked up in tables computed once with the spec's rules: mix rules
 *   (1)-(4), limit = min(max(I, i_min), i_max) with Python's min/max (first argument kept
 *   on a tie), the hybrid current i_min + (i_max - i_min)*weight;
 * - the passive current is i_passive (the FMU passes it; never None);
 * - the filters are the Tustin transforms of observer.bilinear, with the same polynomial
 *   expansion (so the coefficients are bit-identical), the Butterworth cut-off pre-warped,
 *   each section in direct form II transposed; corner accelerometers are reduced to the
 *   centre of gravity by observer.corner_pseudo_inverse.
 * - parameters are checked in the order of ControllerParams.__post_init__ (with
 *   _as_strategy and check_geometry), then ObserverParams.__post_init__, then the filter
 *   design and the pseudo-inverse, with the Python exceptions' texts. Where Python raises
 *   an exception its FMU does not catch (a float overflow in K**n, a division by zero, a
 *   sample count that is not finite), the message is the Python exception's text too.
 *
 * A model of mr_model.h: no FMI symbol here, no allocation.
 */
#include <math.h>
#include <stdio.h>
#include <string.h>

#include "mr_variables.h"

#define PI 3.141592653589793 /* math.pi, the same double */
#define N_CH 7               /* observer channels: heave, pitch, roll, wheels FL, FR, RL, RR */
#define N_OUT 18
/* samples one fmi2DoStep takes at most (suspension_controller.py MAX_SAMPLES_PER_STEP) */
#define MAX_SAMPLES_PER_STEP 1000000.0

enum { PASSIVE = 0, SKYHOOK = 1, COMBINED = 2, GROUNDHOOK = 3, HYBRID = 4 };

/* What depends only on the parameters: fixed when the t0 sample is taken. */
typedef struct {
    int strategy;      /* PASSIVE ... HYBRID */
    int corners;       /* body_input == 1 (CORNERS) */
    int from_height;   /* deflection_rate_from_height */
    double period;     /* sample_period [s] */
    /* control_laws._Lookup */
    double l_f, l_r, half_b_f, half_b_r;    /* [m] */
    double on_off[2];                       /* (i_min, i_max) [A] */
    double passive;                         /* i_passive [A] */
    double limited[2];                      /* limit(i_min), limit(i_max) [A] */
    double combined[2][2];                  /* [vertical on][attitude on]: limit(mix) [A] */
    double hybrid[2][2];                    /* [sky on][ground on]: hybrid current [A] */
    double hybrid_limited[2][2];            /* [sky on][ground on]: limit(hybrid) [A] */
    /* observer: (b0, b1, b2, a1, a2) per second-order section, (b0, b1, a1) first order */
    double lowpass[5], integrator[5], leaky[3], derivative[5];
    double arm_a[4], arm_s[4];              /* corner_arms [m] */
    double pinv[3][4];                      /* corner_pseudo_inverse */
} derived;

/* The model's state (m->state): plain data, copied byte for byte for FMU states. */
typedef struct {
    derived d;
    /* StateObserver, by state variable, indexed by channel (or corner) */
    double lowpass_z1[N_CH], lowpass_z2[N_CH];
    double integrator_z1[N_CH], integrator_z2[N_CH];
    double angle_z1[2];                     /* pitch, roll */
    double derivative_z1[4], derivative_z2[4];
    long long samples;                      /* samples taken after the one at t0 */
    double t0;                              /* start time of the sample grid [s] */
    double y[N_OUT];                        /* the held outputs */
} controller_state;

const size_t mr_model_state_size = sizeof(controller_state);

static const int BODY_CG[3] = {VR_a_g, VR_alpha_theta, VR_alpha_phi};
static const int BODY_CORNERS[4] = {VR_a_s_FL, VR_a_s_FR, VR_a_s_RL, VR_a_s_RR};
static const int WHEEL_ACC[4] = {VR_a_us_FL, VR_a_us_FR, VR_a_us_RL, VR_a_us_RR};
static const int DEFL[4] = {VR_defl_FL, VR_defl_FR, VR_defl_RL, VR_defl_RR};
static const int V_S[4] = {VR_v_s_FL, VR_v_s_FR, VR_v_s_RL, VR_v_s_RR};
static const int V_US[4] = {VR_v_us_FL, VR_v_us_FR, VR_v_us_RL, VR_v_us_RR};
static const int DEFL_RATE[4] = {VR_defl_rate_FL, VR_defl_rate_FR, VR_defl_rate_RL,
                                 VR_defl_rate_RR};
static const int OUT[N_OUT] = {
    VR_I_cmd_FL, VR_I_cmd_FR, VR_I_cmd_RL, VR_I_cmd_RR,
    VR_I_vertical_FL, VR_I_vertical_FR, VR_I_vertical_RL, VR_I_vertical_RR,
    VR_I_attitude_FL, VR_I_attitude_FR, VR_I_attitude_RL, VR_I_attitude_RR,
    VR_theta_used, VR_phi_used,
    VR_defl_rate_used_FL, VR_defl_rate_used_FR, VR_defl_rate_used_RL, VR_defl_rate_used_RR};

/* ---------------------------------------------------------------- parameter messages */

/* {value!r} of an Integer parameter (an int in the Python twin), or of a float if it is
 * not integral. buf must hold 32 chars. */
static const char *int_repr(char *buf, double x) {
    if (x == floor(x) && fabs(x) < 1e18) {
        snprintf(buf, 32, "%lld", (long long)x);
        return buf;
    }
    return mr_repr(buf, x);
}

/* ---------------------------------------------------------------- control_laws.py */

/* limit_current: min(max(current, i_min), i_max), Python's min/max (the first argument
 * unless the second is strictly beyond it) */
static double limit_current(double current, double i_min, double i_max) {
    double lo = i_min > current ? i_min : current;
    return i_max < lo ? i_max : lo;
}

/* _hybrid_value */
static double hybrid_value(int sky_on, int ground_on, double i_min, double i_max,
                           double gamma) {
    double weight = 0.0;
    if (sky_on) weight += gamma;
    if (ground_on) weight += 1.0 - gamma;
    return i_min + (i_max - i_min) * weight;
}

/* mix_currents, rules (1)-(4), with the decisions the tables index by */
static double mix_currents(int vertical_max, int attitude_max, double i_min, double i_max,
                           double alpha) {
    if (vertical_max && attitude_max) return i_max;   /* rule (1) */
    if (!vertical_max && !attitude_max) return i_min; /* rule (2) */
    if (vertical_max) return alpha * i_max;           /* rule (3) */
    return i_min;                                     /* rule (4) */
}

/* ControllerParams.__post_init__ (with _as_strategy and check_geometry) and _Lookup.of.
 * Returns 1, or 0 with the message in msg. */
static int controller_params(const double *v, derived *d, char *msg, size_t n) {
    char a[32], b[32], c[32];
    const double strategy = v[VR_strategy], alpha = v[VR_alpha], i_min = v[VR_i_min];
    const double i_max = v[VR_i_max], i_passive = v[VR_i_passive], gamma = v[VR_gamma];
    static const int geometry[4] = {VR_l_f, VR_l_r, VR_b_f, VR_b_r};
    static const char *const geometry_names[4] = {"l_f", "l_r", "b_f", "b_r"};
    int k, i, j;

    if (!(strategy == floor(strategy) && strategy >= 0.0 && strategy <= 4.0)) {
        snprintf(msg, n, "strategy must be one of 0 (PASSIVE), 1 (SKYHOOK), 2 (COMBINED), "
                 "3 (GROUNDHOOK), 4 (HYBRID) but was %s", int_repr(a, strategy));
        return 0;
    }
    if (!(0.0 <= alpha && alpha <= 1.0)) {
        snprintf(msg, n, "alpha must be in [0, 1] but was %s", mr_repr(a, alpha));
        return 0;
    }
    if (!(i_min >= 0.0 && isfinite(i_min))) {
        snprintf(msg, n, "i_min must be finite and >= 0 A but was %s", mr_repr(a, i_min));
        return 0;
    }
    if (!(i_max > i_min && isfinite(i_max))) {
        snprintf(msg, n, "i_max must be finite and > i_min (%s A) but was %s",
                 mr_repr(a, i_min), mr_repr(b, i_max));
        return 0;
    }
    if (!(i_min <= i_passive && i_passive <= i_max)) {
        snprintf(msg, n, "i_passive must be in [i_min, i_max] = [%s, %s] A but was %s",
                 mr_repr(a, i_min), mr_repr(b, i_max), mr_repr(c, i_passive));
        return 0;
    }
    if (!(0.0 <= gamma && gamma <= 1.0)) {
        snprintf(msg, n, "gamma must be in [0, 1] but was %s", mr_repr(a, gamma));
        return 0;
    }
    for (k = 0; k < 4; k++) { /* check_geometry */
        const double value = v[geometry[k]];
        if (!(value > 0.0 && isfinite(value))) {
            snprintf(msg, n, "%s must be finite and > 0 m but was %s", geometry_names[k],
                     mr_repr(a, value));
            return 0;
        }
    }
    d->strategy = (int)strategy;
    d->l_f = v[VR_l_f];
    d->l_r = v[VR_l_r];
    d->half_b_f = 0.5 * v[VR_b_f];
    d->half_b_r = 0.5 * v[VR_b_r];
    d->on_off[0] = i_min;
    d->on_off[1] = i_max;
    d->passive = i_passive;
    for (i = 0; i < 2; i++) {
        d->limited[i] = limit_current(d->on_off[i], i_min, i_max);
        for (j = 0; j < 2; j++) {
            d->combined[i][j] = limit_current(mix_currents(i, j, i_min, i_max, alpha),
                                              i_min, i_max);
            d->hybrid[i][j] = hybrid_value(i, j, i_min, i_max, gamma);
            d->hybrid_limited[i][j] = limit_current(d->hybrid[i][j], i_min, i_max);
        }
    }
    return 1;
}

/* command_currents, the table version: out[0..3] i_cmd, out[4..7] i_vertical,
 * out[8..11] i_attitude. */
static void command_currents(const derived *d, double theta, double phi, const double *zs,
                             const double *zus, const double *v, double *out) {
    const double *on_off = d->on_off;
    const double pitch_f = fabs(d->l_f * theta), pitch_r = fabs(d->l_r * theta);
    const double roll_f = d->half_b_f * phi, roll_r = d->half_b_r * phi;
    int c[4], a[4], dv[4], k;

    /* eq. (13): the branch of each corner (1: compression), see _eq13_compression */
    if (theta != theta || phi != phi) { /* NaN: no sign test holds, the last branch */
        c[0] = c[1] = c[2] = c[3] = 1;
    } else {
        const int front = theta < 0.0, rear = theta > 0.0;
        const int left = phi < 0.0, right = phi > 0.0;
        c[0] = front ? (left || pitch_f >= roll_f) : (left && pitch_f < -roll_f);
        c[1] = front ? (right || pitch_f >= -roll_f) : (right && pitch_f < roll_f);
        c[2] = rear ? (left || pitch_r >= roll_r) : (left && pitch_r < -roll_r);
        c[3] = rear ? (right || pitch_r >= -roll_r) : (right && pitch_r < roll_r);
    }
    for (k = 0; k < 4; k++) {
        a[k] = c[k] ? v[k] < 0.0 : v[k] >= 0.0;
        out[8 + k] = on_off[a[k]];
    }
    switch (d->strategy) {
    case PASSIVE:
        for (k = 0; k < 4; k++) out[k] = out[4 + k] = d->passive;
        return;
    case SKYHOOK:
    case COMBINED:
        for (k = 0; k < 4; k++) { /* eq. (12), _skyhook_on */
            dv[k] = zs[k] * (zs[k] - zus[k]) >= 0.0;
            out[4 + k] = on_off[dv[k]];
            out[k] = d->strategy == COMBINED ? d->combined[dv[k]][a[k]] : d->limited[dv[k]];
        }
        return;
    case GROUNDHOOK:
        for (k = 0; k < 4; k++) { /* _groundhook_on */
            dv[k] = -zus[k] * (zs[k] - zus[k]) >= 0.0;
            out[k] = d->limited[dv[k]];
            out[4 + k] = on_off[dv[k]];
        }
        return;
    default: /* HYBRID: both decisions */
        for (k = 0; k < 4; k++) {
            const double r = zs[k] - zus[k];
            const int sky = zs[k] * r >= 0.0, ground = -zus[k] * r >= 0.0;
            out[k] = d->hybrid_limited[sky][ground];
            out[4 + k] = d->hybrid[sky][ground];
        }
        return;
    }
}

/* ---------------------------------------------------------------- observer.py */

/* ObserverParams.__post_init__ (its check_geometry has passed in controller_params). */
static int observer_params(const double *v, derived *d, char *msg, size_t n) {
    char a[32], b[32], c[32];
    const double T = v[VR_sample_period], f_c = v[VR_f_c], f_lowpass = v[VR_f_lowpass];
    const double body_input = v[VR_body_input], from_height = v[VR_deflection_rate_from_height];
    double nyquist;

    if (!(T > 0.0 && isfinite(T))) {
        snprintf(msg, n, "sample_period must be finite and > 0 s but was %s", mr_repr(a, T));
        return 0;
    }
    if (!(f_c > 0.0 && isfinite(f_c))) {
        snprintf(msg, n, "f_c must be finite and > 0 Hz but was %s", mr_repr(a, f_c));
        return 0;
    }
    nyquist = 0.5 / T;
    if (!(f_c < f_lowpass && f_lowpass < nyquist)) {
        snprintf(msg, n, "f_lowpass must be in (f_c, 1/(2*sample_period)) = (%s, %s) Hz "
                 "but was %s", mr_repr(a, f_c), mr_repr(b, nyquist), mr_repr(c, f_lowpass));
        return 0;
    }
    if (!(body_input == 0.0 || body_input == 1.0)) {
        snprintf(msg, n, "body_input must be one of 0 (CG), 1 (CORNERS) but was %s",
                 int_repr(a, body_input));
        return 0;
    }
    if (!(from_height == 0.0 || from_height == 1.0)) {
        snprintf(msg, n, "deflection_rate_from_height must be True or False but was %s",
                 mr_repr(a, from_height));
        return 0;
    }
    d->period = T;
    d->corners = body_input == 1.0;
    d->from_height = from_height == 1.0;
    return 1;
}

/* _polymul(p, q) with q = (1, q1), in place: p has len coefficients, room for len + 1 */
static int polymul(double *p, int len, double q1) {
    double out[4];
    int i;
    for (i = 0; i <= len; i++) out[i] = 0.0;
    for (i = 0; i < len; i++) {
        out[i] += p[i] * 1.0;
        out[i + 1] += p[i] * q1;
    }
    for (i = 0; i <= len; i++) p[i] = out[i];
    return len + 1;
}

/* K ** power as Python computes it (libm pow); 0 if Python raises OverflowError. */
static int py_pow(double K, int power, double *result) {
    volatile double exponent = (double)power; /* the libm call, not a folded K*K */
    double r;
    if (power == 0) {
        *result = 1.0;
        return 1;
    }
    r = pow(K, exponent);
    *result = r;
    return !(isinf(r) && isfinite(K));
}

/* bilinear's transform(): poly (order + 1 coefficients, highest power of s first) with
 * s = K*(z - 1)/(z + 1), times (z + 1)**order. Returns 0 on Python's OverflowError. */
static int transform(const double *poly, int order, double K, double *out) {
    int i, j, p, len;
    for (i = 0; i <= order; i++) out[i] = 0.0;
    for (j = 0; j <= order; j++) {
        const int power = order - j;
        double term[4], Kp;
        if (!py_pow(K, power, &Kp)) return 0;
        term[0] = poly[j] * Kp;
        len = 1;
        for (p = 0; p < power; p++) len = polymul(term, len, -1.0);        /* (z - 1) */
        for (p = 0; p < order - power; p++) len = polymul(term, len, 1.0); /* (z + 1) */
        for (i = 0; i <= order; i++) out[i] = out[i] + term[i];
    }
    return 1;
}

/* bilinear(num, den, T) with num already padded to len(den) = order + 1; writes
 * (b0, b1[, b2], a1[, a2]). Returns 1, or 0 with Python's exception text in msg. */
static int bilinear(const double *num, const double *den, int order, double T,
                    double *coefficients, char *msg, size_t n) {
    const double K = 2.0 / T;
    double b[3], a[3], a0;
    int i;
    if (!transform(num, order, K, b) || !transform(den, order, K, a)) {
        snprintf(msg, n, "(34, 'Numerical result out of range')");
        return 0;
    }
    a0 = a[0];
    if (a0 == 0.0) {
        snprintf(msg, n, "float division by zero");
        return 0;
    }
    for (i = 0; i <= order; i++) coefficients[i] = b[i] / a0;
    for (i = 1; i <= order; i++) coefficients[order + i] = a[i] / a0;
    return 1;
}

/* design_filters */
static int design_filters(double T, double f_c, double f_lowpass, derived *d, char *msg,
                          size_t n) {
    const double wc = 2.0 * PI * f_c;
    const double arg = PI * f_lowpass * T;
    double wp;
    if (isinf(arg)) { /* math.tan(inf) */
        snprintf(msg, n, "math domain error");
        return 0;
    }
    wp = 2.0 / T * tan(arg);
    {
        const double butter_den[3] = {1.0, sqrt(2.0) * wp, wp * wp};
        const double lowpass_num[3] = {0.0, 0.0, wp * wp};
        const double integrator_num[3] = {0.0, 1.0, 0.0};
        const double integrator_den[3] = {1.0, 2.0 * wc, wc * wc};
        const double leaky_num[2] = {0.0, 1.0}, leaky_den[2] = {1.0, wc};
        const double derivative_num[3] = {0.0, wp * wp, 0.0};
        return bilinear(lowpass_num, butter_den, 2, T, d->lowpass, msg, n)
            && bilinear(integrator_num, integrator_den, 2, T, d->integrator, msg, n)
            && bilinear(leaky_num, leaky_den, 1, T, d->leaky, msg, n)
            && bilinear(derivative_num, butter_den, 2, T, d->derivative, msg, n);
    }
}

/* corner_arms and corner_pseudo_inverse */
static int corner_geometry(derived *d, double l_f, double l_r, double b_f, double b_r,
                           char *msg, size_t n) {
    double G[4][3], M[3][3], cof[3][3], inv[3][3], det, sum;
    int r, c, k;
    d->arm_a[0] = l_f;
    d->arm_a[1] = l_f;
    d->arm_a[2] = -l_r;
    d->arm_a[3] = -l_r;
    d->arm_s[0] = 0.5 * b_f;
    d->arm_s[1] = -0.5 * b_f;
    d->arm_s[2] = 0.5 * b_r;
    d->arm_s[3] = -0.5 * b_r;
    for (k = 0; k < 4; k++) {
        G[k][0] = 1.0;
        G[k][1] = d->arm_a[k];
        G[k][2] = d->arm_s[k];
    }
    for (r = 0; r < 3; r++) /* Python's sum() starts at 0: 0 + x */
        for (c = 0; c < 3; c++) {
            sum = 0.0;
            for (k = 0; k < 4; k++) sum += G[k][r] * G[k][c];
            M[r][c] = sum;
        }
    for (r = 0; r < 3; r++) /* the adjugate of M */
        for (c = 0; c < 3; c++) {
            const int r1 = r == 0 ? 1 : 0, r2 = r == 2 ? 1 : 2;
            const int c1 = c == 0 ? 1 : 0, c2 = c == 2 ? 1 : 2;
            const double minor = M[r1][c1] * M[r2][c2] - M[r1][c2] * M[r2][c1];
            cof[r][c] = (r + c) % 2 == 0 ? minor : -minor;
        }
    det = 0.0;
    for (c = 0; c < 3; c++) det += M[0][c] * cof[0][c];
    if (!(det > 0.0)) {
        char a[32];
        snprintf(msg, n, "corner geometry must have full rank but det(G^T G) was %s",
                 mr_repr(a, det));
        return 0;
    }
    for (r = 0; r < 3; r++)
        for (c = 0; c < 3; c++) inv[r][c] = cof[c][r] / det;
    for (r = 0; r < 3; r++)
        for (k = 0; k < 4; k++) {
            sum = 0.0;
            for (c = 0; c < 3; c++) sum += inv[r][c] * G[k][c];
            d->pinv[r][k] = sum;
        }
    return 1;
}

/* Everything the parameters decide, in the Python twin's order: ControllerParams,
 * ObserverParams, then the StateObserver's filter design and pseudo-inverse. Returns 1,
 * or 0 with the message in msg (d is then partly written). */
static int derive(const double *v, derived *d, char *msg, size_t n) {
    return controller_params(v, d, msg, n) && observer_params(v, d, msg, n)
        && design_filters(v[VR_sample_period], v[VR_f_c], v[VR_f_lowpass], d, msg, n)
        && corner_geometry(d, v[VR_l_f], v[VR_l_r], v[VR_b_f], v[VR_b_r], msg, n);
}

/* StateObserver.reset: every filter at rest */
static void observer_reset(controller_state *s) {
    memset(s->lowpass_z1, 0, sizeof s->lowpass_z1);
    memset(s->lowpass_z2, 0, sizeof s->lowpass_z2);
    memset(s->integrator_z1, 0, sizeof s->integrator_z1);
    memset(s->integrator_z2, 0, sizeof s->integrator_z2);
    memset(s->angle_z1, 0, sizeof s->angle_z1);
    memset(s->derivative_z1, 0, sizeof s->derivative_z1);
    memset(s->derivative_z2, 0, sizeof s->derivative_z2);
}

/* StateObserver.advance: zs, zus, v (4 each), theta, phi. */
static void observer_advance(controller_state *s, const double *u, double *zs, double *zus,
                             double *v, double *theta, double *phi) {
    const derived *d = &s->d;
    double inputs[N_CH], rates[N_CH];
    int k;
    if (d->corners) { /* cg_from_corners */
        const double c0 = u[BODY_CORNERS[0]], c1 = u[BODY_CORNERS[1]];
        const double c2 = u[BODY_CORNERS[2]], c3 = u[BODY_CORNERS[3]];
        for (k = 0; k < 3; k++)
            inputs[k] = d->pinv[k][0] * c0 + d->pinv[k][1] * c1 + d->pinv[k][2] * c2
                + d->pinv[k][3] * c3;
    } else {
        for (k = 0; k < 3; k++) inputs[k] = u[BODY_CG[k]];
    }
    for (k = 0; k < 4; k++) inputs[3 + k] = u[WHEEL_ACC[k]];
    {
        const double b0 = d->lowpass[0], b1 = d->lowpass[1], b2 = d->lowpass[2];
        const double a1 = d->lowpass[3], a2 = d->lowpass[4];
        const double ib0 = d->integrator[0], ib1 = d->integrator[1], ib2 = d->integrator[2];
        const double ia1 = d->integrator[3], ia2 = d->integrator[4];
        for (k = 0; k < N_CH; k++) {
            const double x = inputs[k];
            const double y = b0 * x + s->lowpass_z1[k]; /* H_lp */
            double rate;
            s->lowpass_z1[k] = b1 * x - a1 * y + s->lowpass_z2[k];
            s->lowpass_z2[k] = b2 * x - a2 * y;
            rate = ib0 * y + s->integrator_z1[k]; /* H_v */
            s->integrator_z1[k] = ib1 * y - ia1 * rate + s->integrator_z2[k];
            s->integrator_z2[k] = ib2 * y - ia2 * rate;
            rates[k] = rate;
        }
    }
    {
        const double b0 = d->leaky[0], b1 = d->leaky[1], a1 = d->leaky[2]; /* H_a */
        const double zdot_g = rates[0], theta_dot = rates[1], phi_dot = rates[2];
        *theta = b0 * theta_dot + s->angle_z1[0];
        s->angle_z1[0] = b1 * theta_dot - a1 * *theta;
        *phi = b0 * phi_dot + s->angle_z1[1];
        s->angle_z1[1] = b1 * phi_dot - a1 * *phi;
        for (k = 0; k < 4; k++) { /* to_corners */
            zs[k] = zdot_g + d->arm_a[k] * theta_dot + d->arm_s[k] * phi_dot;
            zus[k] = rates[3 + k];
        }
    }
    if (d->from_height) {
        const double b0 = d->derivative[0], b1 = d->derivative[1], b2 = d->derivative[2];
        const double a1 = d->derivative[3], a2 = d->derivative[4]; /* H_x */
        for (k = 0; k < 4; k++) {
            const double x = u[DEFL[k]];
            const double y = b0 * x + s->derivative_z1[k];
            s->derivative_z1[k] = b1 * x - a1 * y + s->derivative_z2[k];
            s->derivative_z2[k] = b2 * x - a2 * y;
            v[k] = y;
        }
    } else {
        for (k = 0; k < 4; k++) v[k] = zs[k] - zus[k];
    }
}

/* ---------------------------------------------------------------- suspension_controller.py */

/* _sample: one controller sample from the inputs as they stand, into s->y. */
static void take_sample(const mr_instance *m, controller_state *s) {
    const double *u = m->v;
    double zs[4], zus[4], v[4], theta, phi;
    int k;
    observer_advance(s, u, zs, zus, v, &theta, &phi);
    if (u[VR_use_observer] == 0.0) {
        theta = u[VR_theta];
        phi = u[VR_phi];
        for (k = 0; k < 4; k++) {
            zs[k] = u[V_S[k]];
            zus[k] = u[V_US[k]];
            v[k] = u[DEFL_RATE[k]];
        }
    }
    command_currents(&s->d, theta, phi, zs, zus, v, s->y);
    s->y[12] = theta;
    s->y[13] = phi;
    for (k = 0; k < 4; k++) s->y[14 + k] = v[k];
}

static void write_outputs(mr_instance *m) {
    const controller_state *s = (const controller_state *)m->state;
    int k;
    for (k = 0; k < N_OUT; k++) m->v[OUT[k]] = s->y[k];
}

/* _initial_sample: check the parameters and derive what they decide, reset the observer,
 * take the sample at t0. On invalid parameters nothing changes. */
static mr_status initial_sample(mr_instance *m) {
    controller_state *s = (controller_state *)m->state;
    derived d;
    char msg[512];
    memset(&d, 0, sizeof d);
    if (!derive(m->v, &d, msg, sizeof msg)) {
        mr_log(m, MR_ERROR, "%s", msg);
        return MR_ERROR;
    }
    s->d = d;
    m->parameters_changed = 0;
    observer_reset(s);
    s->samples = 0;
    s->t0 = m->start_time;
    take_sample(m, s);
    return MR_OK;
}

mr_status mr_model_instantiate(mr_instance *m, const char *resource_dir) {
    (void)m;
    (void)resource_dir;
    return MR_OK;
}

void mr_model_free(mr_instance *m) { (void)m; }

void mr_model_reset(mr_instance *m) {
    controller_state *s = (controller_state *)m->state;
    char msg[512];
    memset(s, 0, sizeof *s); /* observer at rest, samples 0, y = 0 */
    if (!derive(m->v, &s->d, msg, sizeof msg)) /* checked (and logged) at initialisation */
        memset(&s->d, 0, sizeof s->d);
    s->t0 = m->start_time;
}

mr_status mr_model_exit_initialization(mr_instance *m) {
    const mr_status status = initial_sample(m);
    write_outputs(m);
    return status;
}

mr_status mr_model_do_step(mr_instance *m, double t, double h) {
    controller_state *s = (controller_state *)m->state;
    /* sample instants t0 + k*T in (t, t + h]; the tolerance absorbs rounding of t + h */
    const double ratio = (t + h - s->t0) / s->d.period + 1e-9;
    if (!(ratio - (double)s->samples <= MAX_SAMPLES_PER_STEP)) { /* also inf and NaN */
        char bt[32], bp[32], bh[32];
        mr_log(m, MR_ERROR, "fmi2DoStep at t=%s s: sample_period = %s s would take %.6g "
               "samples in a step of %s s; at most 1e+06 are taken in one step (a larger "
               "sample_period, or a smaller step)", mr_repr(bt, t), mr_repr(bp, s->d.period),
               ratio - (double)s->samples, mr_repr(bh, h));
        return MR_DISCARD; /* the state as it was: both twins */
    }
    const double last = floor(ratio);
    while ((double)s->samples < last) {
        s->samples += 1;
        take_sample(m, s);
    }
    return MR_OK;
}

mr_status mr_model_outputs(mr_instance *m) {
    mr_status status = MR_OK;
    if (m->phase == MR_INITIALISING) status = initial_sample(m);
    write_outputs(m);
    return status;
}
