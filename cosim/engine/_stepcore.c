/*
 * _mrsc_stepcore: the fixed-step co-simulation loop of cosim.engine.algorithm, in C.
 *
 * The loop that cosim/engine/algorithm.py runs in Python (Gauss-Seidel with midpoint
 * extrapolation of lagging inputs, or Jacobi), over a block of steps, calling the FMUs'
 * fmi2SetReal / fmi2DoStep / fmi2GetReal through the function pointers that fmpy has
 * loaded. It does the same floating-point operations in the same order as the Python
 * loop (build with -ffp-contract=off so that no multiply-add is fused), so the two give
 * the same numbers bit for bit; tests/integration/test_master.py holds them to that.
 *
 * Why: per step the system makes 18 FMI calls. From Python each costs a ctypes call
 * (argument conversion, result conversion) on top of the FMU's own cost, and the routing
 * between them (gathering inputs, scattering outputs, extrapolating) costs numpy calls.
 * Here all of that is plain C; only the FMUs' own cost remains.
 *
 * The caller holds the GIL (this is an ordinary extension function). A Python FMU
 * (pythonfmu) takes the GIL in every call, which for the thread that holds it is a
 * counter increment; releasing it first, as ctypes does, only to have it taken back costs
 * more than the rest of the call. Any other FMU is called with the GIL released
 * (M_RELEASE), as ctypes would: it may run threads that call back into Python. When
 * every route asks for that (a system of native FMUs), the GIL is released once for the
 * whole block instead of around each call: taking it back after each of the 18 calls of a
 * step cost about 0.75 us a step, more than a third of the native car's loop (20 s at
 * 1 ms: 40 -> 25 ms of stepping). The loop itself touches only the caller's buffers,
 * which the buffer views keep alive; a logger callback takes the GIL itself, as it must
 * for a call made with the GIL released.
 * Nothing here allocates, raises or keeps state: every array is the caller's (numpy,
 * through the buffer protocol), and the only state that outlives a call (the previous
 * values of extrapolated inputs and whether there are any) lives in those arrays.
 *
 * run(ptrs, meta, in_idx, in_vr, out_idx, out_vr, ext_pos, prev, in_work, out_work,
 *     values, algorithm, t0, h, k0, n, sys_slots, sys_rows, rec, fmi_ns, timed,
 *     in_factor, in_offset, int_work, str_idx, str_vr, str_work, strings)
 *   -> (done, status, route, function)
 *
 *   ptrs      uint64 [R][10]  fmi2SetReal, fmi2DoStep, fmi2GetReal, component,
 *                             fmi2SetInteger, fmi2GetInteger, fmi2SetBoolean,
 *                             fmi2GetBoolean, fmi2SetString, fmi2GetString
 *   meta      int64  [R][17]  n_in, in_off, n_out, out_off, n_ext, ext_off, have_prev,
 *                             release (1: release the GIL during this route's calls),
 *                             n_in_int, n_in_bool, n_out_int, n_out_bool (of n_in, n_out),
 *                             n_in_str, in_str_off, n_out_str, out_str_off, has_map
 *   in_idx    int64           per route: indices into values of its inputs, in order:
 *                             the Reals, then the Integers and Enumerations, then the
 *                             Booleans (each type has its own fmi2Set and fmi2Get call;
 *                             the value vector holds an Integer or Boolean as a double,
 *                             exactly, a Boolean as 0 or 1)
 *   in_vr     uint32          per route: value references of its inputs
 *   out_idx   int64           per route: indices into values of its outputs, same order
 *   out_vr    uint32          per route: value references of its outputs
 *   ext_pos   int64           per route: positions within its inputs that are extrapolated
 *   prev      float64         per route: their values of the previous step
 *   in_work, out_work float64 scratch, at least the largest n_in and n_out
 *   values    float64 [V]     the system's value vector
 *   algorithm int             0 Gauss-Seidel, 1 Jacobi
 *   t0, h     double          start time and communication step; step k runs from t0 + k*h
 *   k0, n     int             steps k0 .. k0+n-1
 *   sys_slots int64 [S]       indices into values of the system inputs
 *   sys_rows  float64 [n][S]  system inputs at the points k0+1 .. k0+n
 *   rec       float64 [n][V]  receives values after each step
 *   fmi_ns    int64 [R]       nanoseconds inside each route's FMI calls (when timed)
 *   in_factor, in_offset float64, one per in_idx: the affine map of a Real input's
 *                             connection (unit conversion, ssc:LinearTransformation),
 *                             applied where the route has has_map, before extrapolation
 *   int_work  int32           scratch, at least the largest Integer or Boolean count
 *   str_idx   int64           per route: indices into strings of its String inputs, then
 *                             (at out_str_off) of its String outputs
 *   str_vr    uint32          their value references
 *   str_work  uint64          scratch for string pointers, at least the largest count
 *   strings   list            the String values of the system, as bytes (UTF-8); a
 *                             route with Strings keeps the GIL (the list is Python's)
 *
 * Returns the number of steps completed; when one fails (status > fmi2Warning), its
 * status, the route and the function (FN_* below: 0 fmi2SetReal, 1 fmi2DoStep,
 * 2 fmi2GetReal, 3 fmi2SetInteger, 4 fmi2GetInteger, 5 fmi2SetBoolean, 6 fmi2GetBoolean,
 * 7 fmi2SetString, 8 fmi2GetString; 9: a Python error, raised); otherwise 0, -1, -1.
 * A discard of fmi2DoStep is returned like a failure: the caller asks the FMU whether it
 * ended the simulation (fmi2GetBooleanStatus(fmi2Terminated)).
 */
#define PY_SSIZE_T_CLEAN
#include <Python.h>
#include <stdint.h>
#include <math.h>
#include <string.h>
#include <time.h>

typedef int (*set_real_fn)(void *, const unsigned int *, size_t, const double *);
typedef int (*get_real_fn)(void *, const unsigned int *, size_t, double *);
typedef int (*set_int_fn)(void *, const unsigned int *, size_t, const int *);
typedef int (*get_int_fn)(void *, const unsigned int *, size_t, int *);
typedef int (*set_str_fn)(void *, const unsigned int *, size_t, const char *const *);
typedef int (*get_str_fn)(void *, const unsigned int *, size_t, const char **);
typedef int (*do_step_fn)(void *, double, double, int);

enum { M_N_IN, M_IN_OFF, M_N_OUT, M_OUT_OFF, M_N_EXT, M_EXT_OFF, M_HAVE_PREV, M_RELEASE,
       M_N_IN_INT, M_N_IN_BOOL, M_N_OUT_INT, M_N_OUT_BOOL, M_N_IN_STR, M_IN_STR_OFF,
       M_N_OUT_STR, M_OUT_STR_OFF, M_HAS_MAP, M_WIDTH };
enum { P_SET_REAL, P_STEP, P_GET_REAL, P_COMPONENT, P_SET_INT, P_GET_INT, P_SET_BOOL,
       P_GET_BOOL, P_SET_STR, P_GET_STR, P_WIDTH };
enum { FN_SET, FN_STEP, FN_GET, FN_SET_INT, FN_GET_INT, FN_SET_BOOL, FN_GET_BOOL, FN_SET_STR,
       FN_GET_STR, FN_PYTHON };

typedef struct {
    const uint64_t *ptrs;
    int64_t *meta;
    const int64_t *in_idx, *out_idx, *ext_pos, *sys_slots, *str_idx;
    const unsigned int *in_vr, *out_vr, *str_vr;
    double *prev, *in_work, *out_work, *values;
    const double *in_factor, *in_offset;
    int *int_work;
    const char **str_work;
    PyObject *strings;
    int64_t *fmi_ns;
    int timed;
    int release_each;  /* 1: the GIL is held; release it around the calls of M_RELEASE routes */
} Plan;

#define PTR(p, r, k) ((void *)(uintptr_t)(p)->ptrs[P_WIDTH * (r) + (k)])

static int64_t now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (int64_t)ts.tv_sec * 1000000000 + ts.tv_nsec;
}

/* status = call, for route r: with the GIL released if the route asks for it (unless
 * the whole block runs without it), and the time spent added to fmi_ns[r] when timed. */
#define FMI_CALL(p, r, status, call)                                          \
    do {                                                                      \
        int64_t start_ = (p)->timed ? now_ns() : 0;                           \
        if ((p)->release_each && (p)->meta[(r) * M_WIDTH + M_RELEASE]) {      \
            Py_BEGIN_ALLOW_THREADS                                            \
            (status) = (call);                                                \
            Py_END_ALLOW_THREADS                                              \
        } else {                                                              \
            (status) = (call);                                                \
        }                                                                     \
        if ((p)->timed)                                                       \
            (p)->fmi_ns[r] += now_ns() - start_;                              \
    } while (0)

/* Route r's inputs, gathered from values (mapped and extrapolated if asked), set with the
 * call of each type; *fn names the call that failed. */
static int set_inputs(const Plan *p, Py_ssize_t r, int extrapolate, int *fn)
{
    int64_t *m = p->meta + r * M_WIDTH;
    int64_t n_in = m[M_N_IN], n_int = m[M_N_IN_INT], n_bool = m[M_N_IN_BOOL];
    int64_t n_real = n_in - n_int - n_bool;
    const int64_t *idx = p->in_idx + m[M_IN_OFF];
    const unsigned int *vr = p->in_vr + m[M_IN_OFF];
    double *buf = p->in_work;
    void *c = PTR(p, r, P_COMPONENT);
    int status = 0;
    for (int64_t j = 0; j < n_in; j++)
        buf[j] = p->values[idx[j]];
    if (m[M_HAS_MAP]) {
        const double *f = p->in_factor + m[M_IN_OFF], *o = p->in_offset + m[M_IN_OFF];
        for (int64_t j = 0; j < n_real; j++)
            buf[j] = buf[j] * f[j] + o[j];
    }
    if (extrapolate && m[M_N_EXT] > 0) {
        const int64_t *pos = p->ext_pos + m[M_EXT_OFF];
        double *prev = p->prev + m[M_EXT_OFF];
        for (int64_t j = 0; j < m[M_N_EXT]; j++) {
            double current = buf[pos[j]];
            if (m[M_HAVE_PREV])
                buf[pos[j]] = 1.5 * current - 0.5 * prev[j];
            prev[j] = current;
        }
        m[M_HAVE_PREV] = 1;
    }
    if (n_real > 0 || (n_in > 0 && n_int + n_bool == 0)) {
        set_real_fn set = (set_real_fn)(uintptr_t)p->ptrs[P_WIDTH * r + P_SET_REAL];
        *fn = FN_SET;
        FMI_CALL(p, r, status, set(c, vr, (size_t)n_real, buf));
        if (status > 1)
            return status;
    }
    if (n_int > 0) {
        set_int_fn set = (set_int_fn)(uintptr_t)p->ptrs[P_WIDTH * r + P_SET_INT];
        for (int64_t j = 0; j < n_int; j++)
            p->int_work[j] = (int)nearbyint(buf[n_real + j]);
        *fn = FN_SET_INT;
        FMI_CALL(p, r, status, set(c, vr + n_real, (size_t)n_int, p->int_work));
        if (status > 1)
            return status;
    }
    if (n_bool > 0) {
        set_int_fn set = (set_int_fn)(uintptr_t)p->ptrs[P_WIDTH * r + P_SET_BOOL];
        for (int64_t j = 0; j < n_bool; j++)
            p->int_work[j] = buf[n_real + n_int + j] != 0.0;
        *fn = FN_SET_BOOL;
        FMI_CALL(p, r, status, set(c, vr + n_real + n_int, (size_t)n_bool, p->int_work));
        if (status > 1)
            return status;
    }
    if (m[M_N_IN_STR] > 0) {  /* the GIL is held: a route with Strings never releases it */
        const int64_t *sidx = p->str_idx + m[M_IN_STR_OFF];
        for (int64_t j = 0; j < m[M_N_IN_STR]; j++)
            p->str_work[j] = PyBytes_AS_STRING(PyList_GET_ITEM(p->strings, sidx[j]));
        set_str_fn set = (set_str_fn)(uintptr_t)p->ptrs[P_WIDTH * r + P_SET_STR];
        *fn = FN_SET_STR;
        FMI_CALL(p, r, status, set(c, p->str_vr + m[M_IN_STR_OFF], (size_t)m[M_N_IN_STR],
                                   p->str_work));
    }
    return status;
}

static int do_step(const Plan *p, Py_ssize_t r, double time, double h)
{
    do_step_fn fn = (do_step_fn)(uintptr_t)p->ptrs[P_WIDTH * r + P_STEP];
    void *c = PTR(p, r, P_COMPONENT);
    int status;
    FMI_CALL(p, r, status, fn(c, time, h, 1));
    return status;
}

/* Route r's outputs, got with the call of each type and scattered into values. */
static int get_outputs(const Plan *p, Py_ssize_t r, int *fn)
{
    const int64_t *m = p->meta + r * M_WIDTH;
    int64_t n_out = m[M_N_OUT], n_int = m[M_N_OUT_INT], n_bool = m[M_N_OUT_BOOL];
    int64_t n_real = n_out - n_int - n_bool;
    const int64_t *idx = p->out_idx + m[M_OUT_OFF];
    const unsigned int *vr = p->out_vr + m[M_OUT_OFF];
    void *c = PTR(p, r, P_COMPONENT);
    int status = 0;
    if (n_real > 0 || (n_out > 0 && n_int + n_bool == 0)) {
        get_real_fn get = (get_real_fn)(uintptr_t)p->ptrs[P_WIDTH * r + P_GET_REAL];
        *fn = FN_GET;
        FMI_CALL(p, r, status, get(c, vr, (size_t)n_real, p->out_work));
        if (status > 1)
            return status;
        for (int64_t j = 0; j < n_real; j++)
            p->values[idx[j]] = p->out_work[j];
    }
    if (n_int > 0) {
        get_int_fn get = (get_int_fn)(uintptr_t)p->ptrs[P_WIDTH * r + P_GET_INT];
        *fn = FN_GET_INT;
        FMI_CALL(p, r, status, get(c, vr + n_real, (size_t)n_int, p->int_work));
        if (status > 1)
            return status;
        for (int64_t j = 0; j < n_int; j++)
            p->values[idx[n_real + j]] = (double)p->int_work[j];
    }
    if (n_bool > 0) {
        get_int_fn get = (get_int_fn)(uintptr_t)p->ptrs[P_WIDTH * r + P_GET_BOOL];
        *fn = FN_GET_BOOL;
        FMI_CALL(p, r, status, get(c, vr + n_real + n_int, (size_t)n_bool, p->int_work));
        if (status > 1)
            return status;
        for (int64_t j = 0; j < n_bool; j++)
            p->values[idx[n_real + n_int + j]] = p->int_work[j] ? 1.0 : 0.0;
    }
    if (m[M_N_OUT_STR] > 0) {  /* the GIL is held: a route with Strings never releases it */
        get_str_fn get = (get_str_fn)(uintptr_t)p->ptrs[P_WIDTH * r + P_GET_STR];
        *fn = FN_GET_STR;
        FMI_CALL(p, r, status, get(c, p->str_vr + m[M_OUT_STR_OFF], (size_t)m[M_N_OUT_STR],
                                   p->str_work));
        if (status > 1)
            return status;
        const int64_t *sidx = p->str_idx + m[M_OUT_STR_OFF];
        for (int64_t j = 0; j < m[M_N_OUT_STR]; j++) {
            /* copied now: the FMU's pointer is valid only until its next call */
            PyObject *b = PyBytes_FromString(p->str_work[j] ? p->str_work[j] : "");
            if (b == NULL) {
                *fn = FN_PYTHON;
                return 3;
            }
            PyList_SetItem(p->strings, (Py_ssize_t)sidx[j], b);  /* steals b */
        }
    }
    return status;
}

typedef struct {
    const char *name;
    Py_buffer view;
    Py_ssize_t itemsize;
} Arg;

static int check_buffer(Arg *a, Py_ssize_t minimum)
{
    if (a->view.len % a->itemsize != 0 || a->view.len / a->itemsize < minimum) {
        PyErr_Format(PyExc_ValueError, "%s must hold at least %zd items of %zd bytes but "
                     "has %zd bytes", a->name, minimum, a->itemsize, a->view.len);
        return -1;
    }
    return 0;
}

static PyObject *run(PyObject *self, PyObject *args)
{
    (void)self;
    enum { N_ARGS = 21 };
    Arg a[N_ARGS] = {
        {"ptrs", {0}, 8}, {"meta", {0}, 8}, {"in_idx", {0}, 8}, {"in_vr", {0}, 4},
        {"out_idx", {0}, 8}, {"out_vr", {0}, 4}, {"ext_pos", {0}, 8}, {"prev", {0}, 8},
        {"in_work", {0}, 8}, {"out_work", {0}, 8}, {"values", {0}, 8}, {"sys_slots", {0}, 8},
        {"sys_rows", {0}, 8}, {"rec", {0}, 8}, {"fmi_ns", {0}, 8}, {"in_factor", {0}, 8},
        {"in_offset", {0}, 8}, {"int_work", {0}, 4}, {"str_idx", {0}, 8}, {"str_vr", {0}, 4},
        {"str_work", {0}, 8},
    };
    int algorithm, timed;
    double t0, h;
    Py_ssize_t k0, n;
    PyObject *strings;
    if (!PyArg_ParseTuple(args, "y*w*y*y*y*y*y*w*w*w*w*iddnny*y*w*w*py*y*w*y*y*w*O!:run",
                          &a[0].view, &a[1].view, &a[2].view, &a[3].view, &a[4].view,
                          &a[5].view, &a[6].view, &a[7].view, &a[8].view, &a[9].view,
                          &a[10].view, &algorithm, &t0, &h, &k0, &n, &a[11].view,
                          &a[12].view, &a[13].view, &a[14].view, &timed, &a[15].view,
                          &a[16].view, &a[17].view, &a[18].view, &a[19].view, &a[20].view,
                          &PyList_Type, &strings))
        return NULL;  /* PyArg_ParseTuple released what it had taken */

    PyObject *result = NULL;
    Py_ssize_t n_routes = a[0].view.len / (8 * P_WIDTH);
    Py_ssize_t n_values = a[10].view.len / 8;
    Py_ssize_t n_sys = a[11].view.len / 8;
    Py_ssize_t n_strings = PyList_GET_SIZE(strings);
    if (check_buffer(&a[0], 0) < 0 || a[0].view.len % (8 * P_WIDTH) != 0)
        goto done;
    for (Py_ssize_t j = 0; j < n_strings; j++) {
        if (!PyBytes_Check(PyList_GET_ITEM(strings, j))) {
            PyErr_Format(PyExc_TypeError, "run: strings[%zd] must be bytes", j);
            goto done;
        }
    }
    if (check_buffer(&a[1], n_routes * M_WIDTH) < 0 || check_buffer(&a[12], n * n_sys) < 0 ||
        check_buffer(&a[13], n * n_values) < 0 || check_buffer(&a[14], n_routes) < 0)
        goto done;
    if (n < 0 || (algorithm != 0 && algorithm != 1)) {
        PyErr_Format(PyExc_ValueError, "run: n must be >= 0 (was %zd) and algorithm 0 or 1 "
                     "(was %d)", n, algorithm);
        goto done;
    }
    if (!(h > 0.0) || !(t0 == t0)) {  /* PyErr_Format has no %g: the floats as objects */
        PyObject *h_obj = PyFloat_FromDouble(h), *t0_obj = PyFloat_FromDouble(t0);
        if (h_obj && t0_obj)
            PyErr_Format(PyExc_ValueError, "run: h must be > 0 (was %R) and t0 a number "
                         "(was %R)", h_obj, t0_obj);
        Py_XDECREF(h_obj);
        Py_XDECREF(t0_obj);
        goto done;
    }
    for (Py_ssize_t j = 0; j < P_WIDTH * n_routes; j++) {
        if (((const uint64_t *)a[0].view.buf)[j] == 0) {
            PyErr_Format(PyExc_ValueError, "run: route %zd has a null function or instance "
                         "pointer", j / P_WIDTH);
            goto done;
        }
    }
    /* every index must stay inside its array: checked once here, not in the loop */
    const int64_t *meta = (const int64_t *)a[1].view.buf;
    Py_ssize_t n_in_idx = a[2].view.len / 8, n_out_idx = a[4].view.len / 8;
    Py_ssize_t n_ext = a[6].view.len / 8;
    for (Py_ssize_t r = 0; r < n_routes; r++) {
        const int64_t *m = meta + r * M_WIDTH;
        int bad = m[M_N_IN] < 0 || m[M_IN_OFF] < 0 || m[M_IN_OFF] + m[M_N_IN] > n_in_idx
                  || m[M_IN_OFF] + m[M_N_IN] > a[3].view.len / 4
                  || m[M_N_IN] > a[8].view.len / 8
                  || m[M_N_OUT] < 0 || m[M_OUT_OFF] < 0
                  || m[M_OUT_OFF] + m[M_N_OUT] > n_out_idx
                  || m[M_OUT_OFF] + m[M_N_OUT] > a[5].view.len / 4
                  || m[M_N_OUT] > a[9].view.len / 8
                  || m[M_N_EXT] < 0 || m[M_EXT_OFF] < 0 || m[M_EXT_OFF] + m[M_N_EXT] > n_ext
                  || m[M_EXT_OFF] + m[M_N_EXT] > a[7].view.len / 8
                  || m[M_N_IN_INT] < 0 || m[M_N_IN_BOOL] < 0
                  || m[M_N_IN_INT] + m[M_N_IN_BOOL] > m[M_N_IN]
                  || m[M_N_OUT_INT] < 0 || m[M_N_OUT_BOOL] < 0
                  || m[M_N_OUT_INT] + m[M_N_OUT_BOOL] > m[M_N_OUT]
                  || m[M_N_IN_INT] + m[M_N_IN_BOOL] > a[17].view.len / 4
                  || m[M_N_OUT_INT] + m[M_N_OUT_BOOL] > a[17].view.len / 4
                  || m[M_IN_OFF] + m[M_N_IN] > a[15].view.len / 8
                  || m[M_IN_OFF] + m[M_N_IN] > a[16].view.len / 8
                  || m[M_N_IN_STR] < 0 || m[M_IN_STR_OFF] < 0 || m[M_N_OUT_STR] < 0
                  || m[M_OUT_STR_OFF] < 0
                  || m[M_IN_STR_OFF] + m[M_N_IN_STR] > a[18].view.len / 8
                  || m[M_IN_STR_OFF] + m[M_N_IN_STR] > a[19].view.len / 4
                  || m[M_OUT_STR_OFF] + m[M_N_OUT_STR] > a[18].view.len / 8
                  || m[M_OUT_STR_OFF] + m[M_N_OUT_STR] > a[19].view.len / 4
                  || m[M_N_IN_STR] > a[20].view.len / 8 || m[M_N_OUT_STR] > a[20].view.len / 8;
        for (int64_t j = 0; !bad && j < m[M_N_IN_STR] + m[M_N_OUT_STR]; j++) {
            int64_t off = j < m[M_N_IN_STR] ? m[M_IN_STR_OFF] + j
                                            : m[M_OUT_STR_OFF] + (j - m[M_N_IN_STR]);
            int64_t i = ((const int64_t *)a[18].view.buf)[off];
            bad = i < 0 || i >= n_strings;
        }
        for (int64_t j = 0; !bad && j < m[M_N_IN]; j++) {
            int64_t i = ((const int64_t *)a[2].view.buf)[m[M_IN_OFF] + j];
            bad = i < 0 || i >= n_values;
        }
        for (int64_t j = 0; !bad && j < m[M_N_OUT]; j++) {
            int64_t i = ((const int64_t *)a[4].view.buf)[m[M_OUT_OFF] + j];
            bad = i < 0 || i >= n_values;
        }
        for (int64_t j = 0; !bad && j < m[M_N_EXT]; j++) {
            int64_t i = ((const int64_t *)a[6].view.buf)[m[M_EXT_OFF] + j];
            bad = i < 0 || i >= m[M_N_IN];
        }
        if (bad) {
            PyErr_Format(PyExc_ValueError, "run: route %zd has an index outside its arrays",
                         r);
            goto done;
        }
    }
    for (Py_ssize_t j = 0; j < n_sys; j++) {
        int64_t i = ((const int64_t *)a[11].view.buf)[j];
        if (i < 0 || i >= n_values) {
            PyErr_Format(PyExc_ValueError, "run: system input slot %lld is outside the %zd "
                         "values", (long long)i, n_values);
            goto done;
        }
    }

    Plan p = {
        .ptrs = a[0].view.buf, .meta = a[1].view.buf, .in_idx = a[2].view.buf,
        .in_vr = a[3].view.buf, .out_idx = a[4].view.buf, .out_vr = a[5].view.buf,
        .ext_pos = a[6].view.buf, .prev = a[7].view.buf, .in_work = a[8].view.buf,
        .out_work = a[9].view.buf, .values = a[10].view.buf, .sys_slots = a[11].view.buf,
        .fmi_ns = a[14].view.buf, .timed = timed, .in_factor = a[15].view.buf,
        .in_offset = a[16].view.buf, .int_work = a[17].view.buf, .str_idx = a[18].view.buf,
        .str_vr = a[19].view.buf, .str_work = a[20].view.buf, .strings = strings,
    };
    /* every route released: once for the block, not around each call (see the top); a
     * route with Strings keeps the GIL between its calls, for the list of strings */
    int release_all = n_routes > 0;
    for (Py_ssize_t r = 0; r < n_routes; r++)
        release_all = release_all && p.meta[r * M_WIDTH + M_RELEASE]
                      && p.meta[r * M_WIDTH + M_N_IN_STR] == 0
                      && p.meta[r * M_WIDTH + M_N_OUT_STR] == 0;
    p.release_each = !release_all;
    const double *sys_rows = a[12].view.buf;
    double *rec = a[13].view.buf;
    Py_ssize_t done_steps = 0;
    int status = 0, fail_route = -1, fail_fn = -1;
    PyThreadState *released = release_all ? PyEval_SaveThread() : NULL;
    for (Py_ssize_t j = 0; j < n && fail_route < 0; j++) {
        double time = t0 + (double)(k0 + j) * h;
        if (algorithm == 0) {  /* Gauss-Seidel: set, step, get, slave after slave */
            for (Py_ssize_t r = 0; r < n_routes; r++) {
                const int64_t *m = p.meta + r * M_WIDTH;
                int fn = FN_SET;
                if ((m[M_N_IN] > 0 || m[M_N_IN_STR] > 0)
                    && (status = set_inputs(&p, r, 1, &fn)) > 1) {
                    fail_route = (int)r, fail_fn = fn;
                    break;
                }
                if ((status = do_step(&p, r, time, h)) > 1) {
                    fail_route = (int)r, fail_fn = FN_STEP;
                    break;
                }
                if ((m[M_N_OUT] > 0 || m[M_N_OUT_STR] > 0)
                    && (status = get_outputs(&p, r, &fn)) > 1) {
                    fail_route = (int)r, fail_fn = fn;
                    break;
                }
            }
        } else {  /* Jacobi: set all, step all, get all */
            int fn = FN_SET;
            for (Py_ssize_t r = 0; r < n_routes && fail_route < 0; r++) {
                const int64_t *m = p.meta + r * M_WIDTH;
                if ((m[M_N_IN] > 0 || m[M_N_IN_STR] > 0)
                    && (status = set_inputs(&p, r, 0, &fn)) > 1)
                    fail_route = (int)r, fail_fn = fn;
            }
            for (Py_ssize_t r = 0; r < n_routes && fail_route < 0; r++)
                if ((status = do_step(&p, r, time, h)) > 1)
                    fail_route = (int)r, fail_fn = FN_STEP;
            for (Py_ssize_t r = 0; r < n_routes && fail_route < 0; r++) {
                const int64_t *m = p.meta + r * M_WIDTH;
                if ((m[M_N_OUT] > 0 || m[M_N_OUT_STR] > 0)
                    && (status = get_outputs(&p, r, &fn)) > 1)
                    fail_route = (int)r, fail_fn = fn;
            }
        }
        if (fail_route >= 0)
            break;
        for (Py_ssize_t s = 0; s < n_sys; s++)
            p.values[p.sys_slots[s]] = sys_rows[j * n_sys + s];
        memcpy(rec + j * n_values, p.values, (size_t)n_values * sizeof(double));
        done_steps++;
    }
    if (released != NULL)
        PyEval_RestoreThread(released);
    if (PyErr_Occurred())  /* a failed copy of a String, or (never) a logger callback */
        goto done;
    if (fail_route < 0)
        status = 0;
    result = Py_BuildValue("(niii)", done_steps, status, fail_route, fail_fn);

done:
    for (int i = 0; i < N_ARGS; i++)
        PyBuffer_Release(&a[i].view);
    return result;
}

static PyMethodDef methods[] = {
    {"run", run, METH_VARARGS,
     "run(ptrs, meta, in_idx, in_vr, out_idx, out_vr, ext_pos, prev, in_work, out_work, "
     "values, algorithm, t0, h, k0, n, sys_slots, sys_rows, rec, fmi_ns, timed, in_factor, "
     "in_offset, int_work, str_idx, str_vr, str_work, strings) -> "
     "(done, status, route, function): a block of co-simulation steps, see the source."},
    {NULL, NULL, 0, NULL},
};

static struct PyModuleDef module = {
    PyModuleDef_HEAD_INIT, "_mrsc_stepcore",
    "The fixed-step loop of cosim.engine.algorithm in C (same numbers, less overhead).", -1, methods,
    NULL, NULL, NULL, NULL,
};

PyMODINIT_FUNC PyInit__mrsc_stepcore(void)
{
    return PyModule_Create(&module);
}
