/*
 * Lag: a small FMI 2.0 co-simulation FMU written in C against the FMI 2.0 headers that
 * fmpy ships (fmpy/c-code), for the tests of `mr-cosim validate`: an FMU from elsewhere,
 * not built with pythonfmu.
 *
 *   y' = (u - y) / tau, stepped exactly for u held over the step; n counts the steps.
 *
 *   Real     vr 0  u    input, start 1
 *   Real     vr 1  tau  parameter, start 0.1 s
 *   Real     vr 2  y    output
 *   Integer  vr 0  n    output
 *
 * It keeps the FMI 2.0 state machine: a call in the wrong state, a step size that is not
 * positive and finite, or an unknown value reference returns fmi2Error with a log message.
 * It supports getting, setting and serialising its state.
 *
 * Compile-time variants, the deliberately broken FMUs of the tests:
 *   -DLAG_CRASH_IN_DOSTEP   fmi2DoStep writes through a null pointer (SIGSEGV)
 *   -DLAG_CRASH_LATE        ... but only from t = 0.1 s on (after 10 steps of 0.01 s)
 *   -DLAG_ERROR_IN_DOSTEP   fmi2DoStep returns fmi2Error
 *   -DLAG_HANG_IN_DOSTEP    fmi2DoStep never returns
 *   -DLAG_SHARED_STATE      every instance works on one static state (not independent)
 *   -DLAG_NAN_LATE          the output y is NaN from t = 0.5 s on
 *   -DLAG_DISCARD_LATE      fmi2DoStep returns fmi2Discard from t = 0.5 s on, and
 *                           fmi2GetBooleanStatus(fmi2Terminated) says false
 *   -DLAG_NONDETERMINISTIC  each instance adds 1e-3 times its serial number to y
 *   -DLAG_KEEP_NAME_POINTER the instance keeps the instanceName pointer instead of a copy
 *   -DLAG_NULL_ENVIRONMENT  the logger gets NULL instead of the componentEnvironment
 *   -DLAG_OK_UNKNOWN_VR     fmi2GetReal of an unknown value reference returns fmi2OK
 *   -DLAG_FATAL_UNKNOWN_VR  ... returns fmi2Fatal
 *   -DLAG_NO_CANCEL_STEP    fmi2CancelStep is not exported
 *   -DLAG_OTHER_PLATFORM    fmi2GetTypesPlatform returns "lagPlatform", not "default"
 *   -DLAG_ANY_STATE         fmi2DoStep is accepted in any state and with any step size
 *                           (as a plain pythonfmu FMU accepts it)
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

typedef enum { INSTANTIATED, INITIALIZATION, STEPPING, TERMINATED, FAILED } Phase;

typedef struct {
    double time, u, tau, y;
    int n;
} State;

typedef struct {
    fmi2CallbackFunctions cb;
    char name[128];
    const char *name_pointer; /* LAG_KEEP_NAME_POINTER */
    int serial;               /* LAG_NONDETERMINISTIC */
    Phase phase;
    State own;
} Instance;

static int instances_made = 0;

#ifdef LAG_SHARED_STATE
static State shared_state;
#define STATE(inst) (&shared_state)
#else
#define STATE(inst) (&(inst)->own)
#endif

#define SERIAL_MAGIC 0x4c616721u /* "Lag!" */

static void initial_state(State *s) {
    s->time = 0.0;
    s->u = 1.0;
    s->tau = 0.1;
    s->y = 0.0;
    s->n = 0;
}

static void logmsg(Instance *inst, fmi2Status status, const char *msg) {
#ifdef LAG_NULL_ENVIRONMENT
    fmi2ComponentEnvironment env = NULL;
#else
    fmi2ComponentEnvironment env = inst->cb.componentEnvironment;
#endif
#ifdef LAG_KEEP_NAME_POINTER
    const char *name = inst->name_pointer;
#else
    const char *name = inst->name;
#endif
    if (inst->cb.logger)
        inst->cb.logger(env, name, status,
                        status >= fmi2Error ? "logStatusError" : "logAll", "%s", msg);
}

static fmi2Status fail(Instance *inst, const char *msg) {
    logmsg(inst, fmi2Error, msg);
    inst->phase = FAILED;
    return fmi2Error;
}

static fmi2Status wrong_state(Instance *inst, const char *function) {
    char msg[200];
    snprintf(msg, sizeof msg, "%s: illegal call sequence", function);
    return fail(inst, msg);
}

/* ---------------------------------------------------------------- inquire, log */

#ifdef LAG_OTHER_PLATFORM
const char *fmi2GetTypesPlatform(void) { return "lagPlatform"; }
#else
const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }
#endif
const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean on, size_t n,
                               const fmi2String categories[]) {
    (void)c; (void)on; (void)n; (void)categories;
    return fmi2OK;
}

/* ---------------------------------------------------------------- life cycle */

fmi2Component fmi2Instantiate(fmi2String name, fmi2Type type, fmi2String guid,
                              fmi2String resources, const fmi2CallbackFunctions *cb,
                              fmi2Boolean visible, fmi2Boolean loggingOn) {
    (void)resources; (void)visible; (void)loggingOn;
    if (!cb || !name || type != fmi2CoSimulation || !guid ||
        strcmp(guid, "{7a1e6f5e-1c2b-4b8e-9f00-1a9c0ffee001}") != 0)
        return NULL;
    Instance *inst = calloc(1, sizeof(Instance));
    if (!inst) return NULL;
    inst->cb = *cb;
    strncpy(inst->name, name, sizeof inst->name - 1);
    inst->name_pointer = name;
    inst->serial = ++instances_made;
    inst->phase = INSTANTIATED;
    initial_state(STATE(inst));
    return inst;
}

void fmi2FreeInstance(fmi2Component c) { free(c); }

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    Instance *inst = c;
    (void)toleranceDefined; (void)tolerance; (void)stopTimeDefined; (void)stopTime;
    if (inst->phase != INSTANTIATED) return wrong_state(inst, "fmi2SetupExperiment");
    STATE(inst)->time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    Instance *inst = c;
    if (inst->phase != INSTANTIATED) return wrong_state(inst, "fmi2EnterInitializationMode");
    inst->phase = INITIALIZATION;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    Instance *inst = c;
    if (inst->phase != INITIALIZATION) return wrong_state(inst, "fmi2ExitInitializationMode");
    if (!(STATE(inst)->tau > 0.0)) return fail(inst, "tau must be > 0 s");
    inst->phase = STEPPING;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    Instance *inst = c;
    if (inst->phase != STEPPING) return wrong_state(inst, "fmi2Terminate");
    inst->phase = TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    Instance *inst = c;
    inst->phase = INSTANTIATED;
    initial_state(STATE(inst));
    return fmi2OK;
}

/* ---------------------------------------------------------------- values */

static int can_get(Instance *inst) {
    return inst->phase == INITIALIZATION || inst->phase == STEPPING ||
           inst->phase == TERMINATED;
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[]) {
    Instance *inst = c;
    State *s = STATE(inst);
    if (!can_get(inst)) return wrong_state(inst, "fmi2GetReal");
    for (size_t i = 0; i < nvr; i++) {
        switch (vr[i]) {
            case 0: value[i] = s->u; break;
            case 1: value[i] = s->tau; break;
            case 2: value[i] = s->y; break;
#if defined(LAG_OK_UNKNOWN_VR)
            default: value[i] = 0.0; break;
#elif defined(LAG_FATAL_UNKNOWN_VR)
            default:
                logmsg(inst, fmi2Fatal, "fmi2GetReal: unknown value reference");
                return fmi2Fatal;
#else
            default: return fail(inst, "fmi2GetReal: unknown value reference");
#endif
        }
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[]) {
    Instance *inst = c;
    if (!can_get(inst)) return wrong_state(inst, "fmi2GetInteger");
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] != 0) return fail(inst, "fmi2GetInteger: unknown value reference");
        value[i] = STATE(inst)->n;
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[]) {
    (void)vr; (void)value;
    return nvr ? fail(c, "fmi2GetBoolean: unknown value reference") : fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[]) {
    (void)vr; (void)value;
    return nvr ? fail(c, "fmi2GetString: unknown value reference") : fmi2OK;
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[]) {
    Instance *inst = c;
    State *s = STATE(inst);
    if (inst->phase != INSTANTIATED && inst->phase != INITIALIZATION &&
        inst->phase != STEPPING)
        return wrong_state(inst, "fmi2SetReal");
    for (size_t i = 0; i < nvr; i++) {
        if (vr[i] == 0) {
            s->u = value[i];
        } else if (vr[i] == 1 && inst->phase != STEPPING) {
            s->tau = value[i];
        } else {
            return fail(inst, "fmi2SetReal: unknown or non-settable value reference");
        }
    }
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[]) {
    (void)vr; (void)value;
    return nvr ? fail(c, "fmi2SetInteger: no settable Integer variable") : fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[]) {
    (void)vr; (void)value;
    return nvr ? fail(c, "fmi2SetBoolean: no Boolean variable") : fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[]) {
    (void)vr; (void)value;
    return nvr ? fail(c, "fmi2SetString: no String variable") : fmi2OK;
}

/* ---------------------------------------------------------------- FMU state */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *state) {
    Instance *inst = c;
    if (inst->phase == FAILED) return wrong_state(inst, "fmi2GetFMUstate");
    State *copy = *state ? (State *)*state : malloc(sizeof(State));
    if (!copy) return fail(inst, "fmi2GetFMUstate: out of memory");
    *copy = *STATE(inst);
    *state = copy;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate state) {
    Instance *inst = c;
    if (!state) return fail(inst, "fmi2SetFMUstate: null state");
    *STATE(inst) = *(State *)state;
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *state) {
    (void)c;
    if (state) {
        free(*state);
        *state = NULL;
    }
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate state, size_t *size) {
    (void)c; (void)state;
    *size = sizeof(unsigned) + sizeof(State);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate state, fmi2Byte buffer[],
                                 size_t size) {
    unsigned magic = SERIAL_MAGIC;
    if (!state || size < sizeof magic + sizeof(State))
        return fail(c, "fmi2SerializeFMUstate: bad state or buffer too small");
    memcpy(buffer, &magic, sizeof magic);
    memcpy(buffer + sizeof magic, state, sizeof(State));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte buffer[], size_t size,
                                   fmi2FMUstate *state) {
    unsigned magic;
    if (size != sizeof magic + sizeof(State))
        return fail(c, "fmi2DeSerializeFMUstate: wrong size");
    memcpy(&magic, buffer, sizeof magic);
    if (magic != SERIAL_MAGIC) return fail(c, "fmi2DeSerializeFMUstate: not a Lag state");
    State *copy = *state ? (State *)*state : malloc(sizeof(State));
    if (!copy) return fail(c, "fmi2DeSerializeFMUstate: out of memory");
    memcpy(copy, buffer + sizeof magic, sizeof(State));
    *state = copy;
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference u[],
                                        size_t nu, const fmi2ValueReference z[], size_t nz,
                                        const fmi2Real dv[], fmi2Real dz[]) {
    (void)u; (void)nu; (void)z; (void)nz; (void)dv; (void)dz;
    return fail(c, "fmi2GetDirectionalDerivative is not supported");
}

/* ---------------------------------------------------------------- co-simulation */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                       size_t nvr, const fmi2Integer order[],
                                       const fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    return fail(c, "fmi2SetRealInputDerivatives is not supported");
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[],
                                        fmi2Real value[]) {
    (void)vr; (void)nvr; (void)order; (void)value;
    return fail(c, "fmi2GetRealOutputDerivatives is not supported");
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real t, fmi2Real h,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    Instance *inst = c;
    State *s = STATE(inst);
    (void)t; (void)noSetFMUStatePriorToCurrentPoint;
#ifdef LAG_CRASH_IN_DOSTEP
    {
        volatile int *nowhere = NULL;
        *nowhere = 1;
    }
#endif
#ifdef LAG_HANG_IN_DOSTEP
    for (volatile unsigned long k = 0;; k++) {
    }
#endif
#ifdef LAG_CRASH_LATE
    if (t >= 0.1 - 1e-9) {
        volatile int *nowhere = NULL;
        *nowhere = 1;
    }
#endif
#ifdef LAG_ERROR_IN_DOSTEP
    return fail(inst, "fmi2DoStep: deliberate error of the LAG_ERROR_IN_DOSTEP variant");
#endif
#ifdef LAG_DISCARD_LATE
    if (t >= 0.5 - 1e-9) return fmi2Discard;  /* a refused step, not the end of the run */
#endif
#ifdef LAG_ANY_STATE
    if (!(h > 0.0)) return fmi2OK;
#else
    if (inst->phase != STEPPING) return wrong_state(inst, "fmi2DoStep");
    if (!(h > 0.0) || !isfinite(h))
        return fail(inst, "fmi2DoStep: the communication step size must be > 0 and finite");
#endif
    s->y = s->u + (s->y - s->u) * exp(-h / s->tau);
#ifdef LAG_NONDETERMINISTIC
    s->y += 1e-3 * inst->serial;
#endif
#ifdef LAG_NAN_LATE
    if (t + h >= 0.5 - 1e-9) s->y = NAN;
#endif
    s->time += h;
    s->n += 1;
    return fmi2OK;
}

#ifndef LAG_NO_CANCEL_STEP
fmi2Status fmi2CancelStep(fmi2Component c) {
    (void)c;
    return fmi2OK;
}
#endif

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    (void)s; (void)value;
    return fail(c, "fmi2GetStatus is not supported");
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    Instance *inst = c;
    if (s != fmi2LastSuccessfulTime) return fail(inst, "fmi2GetRealStatus: unsupported kind");
    *value = STATE(inst)->time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    (void)s; (void)value;
    return fail(c, "fmi2GetIntegerStatus is not supported");
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
#ifdef LAG_DISCARD_LATE
    if (s == fmi2Terminated && value != NULL) {  /* it does not want to end the run */
        *value = fmi2False;
        return fmi2OK;
    }
#endif
    (void)s; (void)value;
    return fail(c, "fmi2GetBooleanStatus is not supported");
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    (void)s; (void)value;
    return fail(c, "fmi2GetStringStatus is not supported");
}
