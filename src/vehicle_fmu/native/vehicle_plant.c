/* vehicle_plant.c: the native (C99) twin of the VehiclePlant FMU, the linear 7-DOF full
 * vehicle of the paper, eqs. (1)-(5), stepped by exact zero-order hold.
 *
 * It mirrors src/vehicle_fmu/physics.py (state_space, output_matrices, expm,
 * discretize_zoh, PlantModel) formula for formula, and holds no FMI symbol: the shared
 * glue (cosim/build/fmi_glue/fmi2_glue.c) calls the mr_model_* functions of mr_model.h.
 *
 * Conventions (physics.py's docstring):
 * - vertical displacements positive up, from the static equilibrium under gravity;
 *   theta > 0 nose up (pitch), phi > 0 left side up (roll);
 * - corners FL, FR, RL, RR; corner body heave z_s_i = z_g + a_i theta + s_i phi with
 *   a = (l_f, l_f, -l_r, -l_r), s = (+b_f/2, -b_f/2, +b_r/2, -b_r/2);
 * - suspension deflection x_i = z_s_i - z_us_i, positive in extension; the damper force
 *   F_MR_i is positive in extension (down on the body, up on the wheel); the passive force
 *   is F_s_i = -k_s_i x_i - c_s v_i; the dynamic tyre load is k_t_i (z_r_i - z_us_i);
 * - state x = [q, dq/dt], q = [z_g, theta, phi, z_us_FL, z_us_FR, z_us_RL, z_us_RR];
 *   input u = [z_r_FL..z_r_RR, F_MR_FL..F_MR_RR] (VRs road_FL..F_damper_RR);
 *   outputs in physics.OUTPUT_NAMES order (VRs z_g..tyre_load_dyn_RR).
 *
 * x' = A x + B u, y = Cy x + Dy u; a step of h is x <- Phi x + Gamma u with
 * [Phi, Gamma] the top rows of exp([[A, B], [0, 0]] h) (Higham 2005, Pade 13), computed
 * when h differs from the last step's and kept in the state. Matrices are rebuilt from
 * the parameters in m->v whenever m->parameters_changed is set.
 */
#include <math.h>
#include <string.h>

#include "mr_variables.h"

#define N_DOF 7
#define N_STATE 14
#define N_INPUT 8
#define N_OUTPUT 45
#define N_BIG (N_STATE + N_INPUT)

/* The layout this file relies on: inputs and outputs at contiguous VRs, in order. */
#if VR_road_FR != VR_road_FL + 1 || VR_road_RL != VR_road_FL + 2 || \
    VR_road_RR != VR_road_FL + 3 || VR_F_damper_FL != VR_road_FL + 4 || \
    VR_F_damper_FR != VR_road_FL + 5 || VR_F_damper_RL != VR_road_FL + 6 || \
    VR_F_damper_RR != VR_road_FL + 7
#error "vehicle_plant.c: the 8 inputs must have contiguous value references"
#endif
#if VR_tyre_load_dyn_RR - VR_z_g + 1 != N_OUTPUT || VR_alpha_phi != VR_z_g + 8 || \
    VR_z_s_FL != VR_z_g + 9 || VR_a_us_RR != VR_z_g + 32
#error "vehicle_plant.c: the 45 outputs must have contiguous value references"
#endif

/* The model's state (m->state): plain data, copied byte for byte for FMU states. */
typedef struct {
    double x[N_STATE];
    double A[N_STATE][N_STATE];
    double B[N_STATE][N_INPUT];
    double Cy[N_OUTPUT][N_STATE];
    double Dy[N_OUTPUT][N_INPUT];
    double Phi[N_STATE][N_STATE];  /* for the step size h_cached */
    double Gamma[N_STATE][N_INPUT];
    double h_cached;
    int built;   /* A, B, Cy, Dy are those of the parameters in m->v */
    int cached;  /* Phi, Gamma are those of A, B and h_cached */
} plant_state;

const size_t mr_model_state_size = sizeof(plant_state);

/* ----------------------------------------------------------------- the matrices */

/* physics.state_space and physics.output_matrices, entry by entry (the products with
 * the zero blocks of the numpy expressions add exact zeros and are left out). */
static void build_matrices(const double *v, plant_state *s)
{
    const double lf = v[VR_cg_to_front_axle], lr = v[VR_cg_to_rear_axle];
    const double bf = v[VR_track_front], br = v[VR_track_rear];
    const double ks[4] = {v[VR_spring_stiffness_front], v[VR_spring_stiffness_front],
                          v[VR_spring_stiffness_rear], v[VR_spring_stiffness_rear]};
    const double kt[4] = {v[VR_tyre_stiffness_front], v[VR_tyre_stiffness_front],
                          v[VR_tyre_stiffness_rear], v[VR_tyre_stiffness_rear]};
    const double cs = v[VR_passive_damping];
    const double mass[N_DOF] = {v[VR_sprung_mass], v[VR_pitch_inertia], v[VR_roll_inertia],
                                v[VR_unsprung_mass_front], v[VR_unsprung_mass_front],
                                v[VR_unsprung_mass_rear], v[VR_unsprung_mass_rear]};
    double T[4][3], G[4][N_DOF], K[N_DOF][N_DOF], C[N_DOF][N_DOF], Bq[N_DOF][N_INPUT];
    double minv[N_DOF];
    int i, j, k, r;

    /* corner_geometry: z_s = T [z_g, theta, phi]; G = [T, -I]: x = G q */
    T[0][0] = 1.0; T[0][1] = lf;  T[0][2] = +bf / 2;
    T[1][0] = 1.0; T[1][1] = lf;  T[1][2] = -bf / 2;
    T[2][0] = 1.0; T[2][1] = -lr; T[2][2] = +br / 2;
    T[3][0] = 1.0; T[3][1] = -lr; T[3][2] = -br / 2;
    memset(G, 0, sizeof G);
    for (i = 0; i < 4; i++) {
        for (k = 0; k < 3; k++)
            G[i][k] = T[i][k];
        G[i][3 + i] = -1.0;
    }

    /* system_matrices: K = G' diag(ks) G + diag(0, kt), C = G' diag(cs) G, Bq */
    for (j = 0; j < N_DOF; j++) {
        for (k = 0; k < N_DOF; k++) {
            double sk = 0.0, sc = 0.0;
            for (i = 0; i < 4; i++) {
                sk += (G[i][j] * ks[i]) * G[i][k];
                sc += (G[i][j] * cs) * G[i][k];
            }
            K[j][k] = sk;
            C[j][k] = sc;
        }
    }
    for (i = 0; i < 4; i++)
        K[3 + i][3 + i] += kt[i];
    memset(Bq, 0, sizeof Bq);
    for (i = 0; i < 4; i++) {
        Bq[3 + i][i] = kt[i];  /* road through the tyre */
        for (j = 0; j < N_DOF; j++)
            Bq[j][4 + i] = -G[i][j];  /* F_MR: down on the body, up on the wheel */
    }

    /* state_space: A = [[0, I], [-Minv K, -Minv C]], B = [[0], [Minv Bq]] */
    for (j = 0; j < N_DOF; j++)
        minv[j] = 1.0 / mass[j];
    memset(s->A, 0, sizeof s->A);
    memset(s->B, 0, sizeof s->B);
    for (j = 0; j < N_DOF; j++) {
        s->A[j][N_DOF + j] = 1.0;
        for (k = 0; k < N_DOF; k++) {
            s->A[N_DOF + j][k] = -minv[j] * K[j][k];
            s->A[N_DOF + j][N_DOF + k] = -minv[j] * C[j][k];
        }
        for (k = 0; k < N_INPUT; k++)
            s->B[N_DOF + j][k] = minv[j] * Bq[j][k];
    }

    /* output_matrices, rows in OUTPUT_NAMES order */
    memset(s->Cy, 0, sizeof s->Cy);
    memset(s->Dy, 0, sizeof s->Dy);
    r = 0;
    for (k = 0; k < 3; k++, r++)  /* z_g, theta, phi */
        s->Cy[r][k] = 1.0;
    for (k = 0; k < 3; k++, r++)  /* v_g, omega_theta, omega_phi */
        s->Cy[r][N_DOF + k] = 1.0;
    for (k = 0; k < 3; k++, r++) {  /* a_g, alpha_theta, alpha_phi */
        memcpy(s->Cy[r], s->A[N_DOF + k], sizeof s->Cy[r]);
        memcpy(s->Dy[r], s->B[N_DOF + k], sizeof s->Dy[r]);
    }
    for (i = 0; i < 4; i++, r++)  /* z_s */
        for (k = 0; k < 3; k++)
            s->Cy[r][k] = T[i][k];
    for (i = 0; i < 4; i++, r++)  /* v_s */
        for (k = 0; k < 3; k++)
            s->Cy[r][N_DOF + k] = T[i][k];
    for (i = 0; i < 4; i++, r++) {  /* a_s = T [a_g, alpha_theta, alpha_phi] */
        for (j = 0; j < N_STATE; j++) {
            double acc = 0.0;
            for (k = 0; k < 3; k++)
                acc += T[i][k] * s->A[N_DOF + k][j];
            s->Cy[r][j] = acc;
        }
        for (j = 0; j < N_INPUT; j++) {
            double acc = 0.0;
            for (k = 0; k < 3; k++)
                acc += T[i][k] * s->B[N_DOF + k][j];
            s->Dy[r][j] = acc;
        }
    }
    for (i = 0; i < 4; i++, r++)  /* z_us */
        s->Cy[r][3 + i] = 1.0;
    for (i = 0; i < 4; i++, r++)  /* v_us */
        s->Cy[r][N_DOF + 3 + i] = 1.0;
    for (i = 0; i < 4; i++, r++) {  /* a_us */
        memcpy(s->Cy[r], s->A[N_DOF + 3 + i], sizeof s->Cy[r]);
        memcpy(s->Dy[r], s->B[N_DOF + 3 + i], sizeof s->Dy[r]);
    }
    for (i = 0; i < 4; i++, r++)  /* defl = G q */
        for (k = 0; k < N_DOF; k++)
            s->Cy[r][k] = G[i][k];
    for (i = 0; i < 4; i++, r++)  /* defl_rate = G dq/dt */
        for (k = 0; k < N_DOF; k++)
            s->Cy[r][N_DOF + k] = G[i][k];
    for (i = 0; i < 4; i++, r++) {  /* tyre_load_dyn = k_t (z_r - z_us) */
        s->Cy[r][3 + i] = -kt[i];
        s->Dy[r][i] = kt[i];
    }
    /* r == N_OUTPUT here */
}

/* Matrices of the current parameters, built if they are not (or the parameters changed). */
static plant_state *current(mr_instance *m)
{
    plant_state *s = (plant_state *)m->state;
    if (!s->built || m->parameters_changed) {
        build_matrices(m->v, s);
        s->built = 1;
        s->cached = 0;
        m->parameters_changed = 0;
    }
    return s;
}

/* ------------------------------------------------------- the matrix exponential */

typedef double big_matrix[N_BIG][N_BIG];

/* c = a b, the sums in ascending k (c must not alias a or b; a and b are only read). */
static void matmul(big_matrix c, big_matrix a, big_matrix b)
{
    int i, j, k;
    for (i = 0; i < N_BIG; i++) {
        for (j = 0; j < N_BIG; j++)
            c[i][j] = 0.0;
        for (k = 0; k < N_BIG; k++) {
            const double aik = a[i][k];
            for (j = 0; j < N_BIG; j++)
                c[i][j] += aik * b[k][j];
        }
    }
}

/* Solve a r = b for r (into b) by LU with partial pivoting, as LAPACK dgesv; a is
 * overwritten by its factors. Returns 0, or -1 if a is exactly singular. */
static int solve(big_matrix a, big_matrix b)
{
    int i, j, k;
    for (k = 0; k < N_BIG; k++) {
        int p = k;
        double big = fabs(a[k][k]), inv;
        for (i = k + 1; i < N_BIG; i++) {
            if (fabs(a[i][k]) > big) {
                big = fabs(a[i][k]);
                p = i;
            }
        }
        if (a[p][k] == 0.0)
            return -1;
        if (p != k) {
            for (j = 0; j < N_BIG; j++) {
                double t = a[k][j];
                a[k][j] = a[p][j];
                a[p][j] = t;
                t = b[k][j];
                b[k][j] = b[p][j];
                b[p][j] = t;
            }
        }
        inv = 1.0 / a[k][k];
        for (i = k + 1; i < N_BIG; i++) {
            const double l = a[i][k] *= inv;
            for (j = k + 1; j < N_BIG; j++)
                a[i][j] -= l * a[k][j];
            for (j = 0; j < N_BIG; j++)  /* forward substitution, L unit lower */
                b[i][j] -= l * b[k][j];
        }
    }
    for (k = N_BIG - 1; k >= 0; k--) {  /* back substitution, U */
        for (j = 0; j < N_BIG; j++)
            b[k][j] /= a[k][k];
        for (i = 0; i < k; i++) {
            const double u = a[i][k];
            for (j = 0; j < N_BIG; j++)
                b[i][j] -= u * b[k][j];
        }
    }
    return 0;
}

static const double PADE13[14] = {
    64764752532480000.0, 32382376266240000.0, 7771770303897600.0,
    1187353796428800.0, 129060195264000.0, 10559470521600.0, 670442572800.0,
    33522128640.0, 1323241920.0, 40840800.0, 960960.0, 16380.0, 182.0, 1.0};

/* physics.expm: e^a by scaling and squaring with the [13/13] Pade approximant (Higham,
 * SIAM J. Matrix Anal. Appl. 26(4), 2005, Algorithm 2.3, degree-13 branch), in place.
 * Returns 0, or -1 if the 1-norm is not finite or the denominator is singular. */
static int expm(big_matrix a)
{
    static const double theta13 = 5.371920351148152;
    const double *b = PADE13;
    big_matrix a2, a4, a6, u, v, t;
    double norm = 0.0, scale;
    int i, j, s = 0, q;

    for (j = 0; j < N_BIG; j++) {  /* 1-norm: the largest column sum */
        double col = 0.0;
        for (i = 0; i < N_BIG; i++)
            col += fabs(a[i][j]);
        if (!isfinite(col))
            return -1;
        if (col > norm)
            norm = col;
    }
    if (norm > theta13) {
        s = (int)ceil(log2(norm / theta13));
        if (s < 0)
            s = 0;
    }
    scale = ldexp(1.0, s);  /* 2.0 ** s, exact */
    for (i = 0; i < N_BIG; i++)
        for (j = 0; j < N_BIG; j++)
            a[i][j] = a[i][j] / scale;

    matmul(a2, a, a);
    matmul(a4, a2, a2);
    matmul(a6, a2, a4);
    /* u = a (a6 (b13 a6 + b11 a4 + b9 a2) + b7 a6 + b5 a4 + b3 a2 + b1 I) */
    for (i = 0; i < N_BIG; i++)
        for (j = 0; j < N_BIG; j++)
            t[i][j] = b[13] * a6[i][j] + b[11] * a4[i][j] + b[9] * a2[i][j];
    matmul(v, a6, t);  /* v as scratch */
    for (i = 0; i < N_BIG; i++) {
        for (j = 0; j < N_BIG; j++)
            t[i][j] = v[i][j] + b[7] * a6[i][j] + b[5] * a4[i][j] + b[3] * a2[i][j];
        t[i][i] += b[1];
    }
    matmul(u, a, t);
    /* v = a6 (b12 a6 + b10 a4 + b8 a2) + b6 a6 + b4 a4 + b2 a2 + b0 I */
    for (i = 0; i < N_BIG; i++)
        for (j = 0; j < N_BIG; j++)
            t[i][j] = b[12] * a6[i][j] + b[10] * a4[i][j] + b[8] * a2[i][j];
    matmul(v, a6, t);
    for (i = 0; i < N_BIG; i++) {
        for (j = 0; j < N_BIG; j++)
            v[i][j] = v[i][j] + b[6] * a6[i][j] + b[4] * a4[i][j] + b[2] * a2[i][j];
        v[i][i] += b[0];
    }
    /* r = solve(v - u, v + u) into a */
    for (i = 0; i < N_BIG; i++) {
        for (j = 0; j < N_BIG; j++) {
            const double vij = v[i][j], uij = u[i][j];
            t[i][j] = vij - uij;
            a[i][j] = vij + uij;
        }
    }
    if (solve(t, a) != 0)
        return -1;
    for (q = 0; q < s; q++) {
        matmul(t, a, a);
        memcpy(a, t, sizeof(big_matrix));
    }
    return 0;
}

/* physics.EXPM_NORM_LIMIT: theta_13 * 2**50 */
#define EXPM_NORM_LIMIT (5.371920351148152 * 1125899906842624.0)

/* physics.discretize_zoh: Phi, Gamma of step h into s->Phi, s->Gamma. Returns 0 or -1. */
static int discretize(plant_state *s, double h)
{
    big_matrix e;
    double phi[N_STATE][N_STATE], gamma[N_STATE][N_INPUT];
    int i, j;

    memset(e, 0, sizeof e);
    for (i = 0; i < N_STATE; i++) {
        for (j = 0; j < N_STATE; j++)
            e[i][j] = s->A[i][j] * h;
        for (j = 0; j < N_INPUT; j++)
            e[i][N_STATE + j] = s->B[i][j] * h;
    }
    /* physics.EXPM_NORM_LIMIT: no exponential past 50 squarings, in both twins */
    for (j = 0; j < N_BIG; j++) {
        double col = 0.0;
        for (i = 0; i < N_BIG; i++)
            col += fabs(e[i][j]);
        if (!(col <= EXPM_NORM_LIMIT))
            return -1;
    }
    if (expm(e) != 0)
        return -1;
    for (i = 0; i < N_STATE; i++) {
        for (j = 0; j < N_STATE; j++) {
            if (!isfinite(e[i][j]))
                return -1;
            phi[i][j] = e[i][j];
        }
        for (j = 0; j < N_INPUT; j++) {
            if (!isfinite(e[i][N_STATE + j]))
                return -1;
            gamma[i][j] = e[i][N_STATE + j];
        }
    }
    memcpy(s->Phi, phi, sizeof phi);
    memcpy(s->Gamma, gamma, sizeof gamma);
    s->h_cached = h;
    s->cached = 1;
    return 0;
}

/* ----------------------------------------------------------- the model interface */

mr_status mr_model_instantiate(mr_instance *m, const char *resource_dir)
{
    (void)m;
    (void)resource_dir;
    return MR_OK;
}

void mr_model_free(mr_instance *m)
{
    (void)m;
}

void mr_model_reset(mr_instance *m)
{
    plant_state *s = (plant_state *)m->state;
    memset(s->x, 0, sizeof s->x);
    s->built = 0;  /* rebuilt from m->v at the next use */
    s->cached = 0;
}

mr_status mr_model_exit_initialization(mr_instance *m)
{
    plant_state *s = current(m);
    memset(s->x, 0, sizeof s->x);  /* at rest in the static equilibrium */
    return MR_OK;
}

mr_status mr_model_do_step(mr_instance *m, double t, double h)
{
    plant_state *s = current(m);
    const double *u = m->v + VR_road_FL;
    double x_new[N_STATE];
    int i, j;

    (void)t;
    if (!s->cached || s->h_cached != h) {
        if (discretize(s, h) != 0) {
            char buf[32];
            mr_log(m, MR_ERROR, "cannot discretise the plant for the step size %s s: the "
                   "matrix exponential of [[A, B], [0, 0]] h is not finite, or the 1-norm of "
                   "that matrix is above 6.05e+15 (check the parameters)", mr_repr(buf, h));
            return MR_DISCARD; /* the state as it was: both twins */
        }
    }
    for (i = 0; i < N_STATE; i++) {  /* x = Phi x + Gamma u */
        double px = 0.0, gu = 0.0;
        for (j = 0; j < N_STATE; j++)
            px += s->Phi[i][j] * s->x[j];
        for (j = 0; j < N_INPUT; j++)
            gu += s->Gamma[i][j] * u[j];
        x_new[i] = px + gu;
    }
    memcpy(s->x, x_new, sizeof x_new);
    return MR_OK;
}

mr_status mr_model_outputs(mr_instance *m)
{
    plant_state *s = current(m);
    const double *u = m->v + VR_road_FL;
    double *y = m->v + VR_z_g;
    int i, j;

    for (i = 0; i < N_OUTPUT; i++) {  /* y = Cy x + Dy u */
        double cx = 0.0, du = 0.0;
        for (j = 0; j < N_STATE; j++)
            cx += s->Cy[i][j] * s->x[j];
        for (j = 0; j < N_INPUT; j++)
            du += s->Dy[i][j] * u[j];
        y[i] = cx + du;
    }
    return MR_OK;
}
