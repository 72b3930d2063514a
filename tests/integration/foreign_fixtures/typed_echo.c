/* TypedEcho: an FMI 2.0 co-simulation FMU written from the standard alone, as a third party
 * would write it (no code of the project that tests it, only the three standard FMI 2.0
 * headers). It echoes one variable of every FMI type, so that a master's typed connections,
 * units, unconnected inputs, self-termination and FMU-state handling can be checked against
 * closed-form values:
 *
 *   Real    y        = gain*u + bias          (unit m; bias is an input left unconnected)
 *   Real    w        = v
 *   Integer n_out    = n_in + 1
 *   Integer steps    = fmi2DoStep calls completed since initialisation
 *   Boolean b_out    = !b_in
 *   String  s_out    = "echo:" + s_in         (s_in at most ECHO_STRING_MAX - 1 characters)
 *   Enum    mode_out = ((mode_in - 1 + steps) % 3) + 1   (Mode: off=1, on=2, boost=3)
 *
 * Every output is computed from the current inputs when it is read (direct feedthrough).
 * fmi2DoStep(t, h) with t >= stop_time - 1e-9 does not step: it returns fmi2Discard, and then
 * fmi2GetBooleanStatus(fmi2Terminated) is true and fmi2GetRealStatus(fmi2LastSuccessfulTime)
 * is t (FMI 2.0.4 section 4.2.3).
 *
 * Which call is allowed in which state is one table of masks (after the FMI 2.0.4 co-simulation
 * state machine, section 4.2.4); a call in another state logs "Illegal call sequence" and
 * returns fmi2Error without changing anything. Memory comes from the host's callbacks only,
 * and fmi2DoStep allocates nothing.
 *
 * Build: cc -std=c99 -shared -fPIC -I<folder of the FMI 2.0 headers> typed_echo.c
 *            -o TypedEcho.so
 * ECHO_STOP_TIME (a compile-time define) changes the start value of stop_time; the
 * modelDescription.xml must then say the same start. With ECHO_RESET_FAILS defined,
 * fmi2Reset logs an error and returns fmi2Error (an FMU a master cannot reset).
 */
#include <stdarg.h>
#include <stdio.h>
#include <string.h>

#include "fmi2Functions.h"

#define ECHO_GUID "{6f1c7c1e-2b8e-4d64-9a57-3c0d2b5e7a11}"
#ifndef ECHO_STOP_TIME
#define ECHO_STOP_TIME 1e9
#endif
#define ECHO_STRING_MAX 256          /* bytes of s_in, the terminating NUL included */
#define ECHO_PREFIX "echo:"
#define ECHO_PREFIX_LEN 5
#define ECHO_TIME_EPS 1e-9
#define ECHO_STATE_MAGIC 0x54454331u /* "TEC1" */

/* value references (modelDescription.xml) */
enum { VR_U = 0, VR_BIAS = 1, VR_GAIN = 2, VR_STOP_TIME = 3, VR_Y = 4, VR_V = 5, VR_W = 6,
       N_REAL = 7 };
enum { VR_N_IN = 0, VR_N_OUT = 1, VR_STEPS = 2, VR_MODE_IN = 3, VR_MODE_OUT = 4,
       N_INTEGER = 5 };
enum { VR_B_IN = 0, VR_B_OUT = 1, N_BOOLEAN = 2 };
enum { VR_S_IN = 0, VR_S_OUT = 1, N_STRING = 2 };

/* states of FMI 2.0.4 section 4.2.4, one bit each */
typedef enum {
    S_INSTANTIATED = 1 << 0,
    S_INIT_MODE = 1 << 1,
    S_STEP_COMPLETE = 1 << 2,
    S_STEP_FAILED = 1 << 3,
    S_TERMINATED = 1 << 4
} EchoPhase;

#define ANY_STATE (S_INSTANTIATED | S_INIT_MODE | S_STEP_COMPLETE | S_STEP_FAILED | S_TERMINATED)
#define M_SetDebugLogging ANY_STATE
#define M_SetupExperiment S_INSTANTIATED
#define M_EnterInitializationMode S_INSTANTIATED
#define M_ExitInitializationMode S_INIT_MODE
#define M_Terminate (S_STEP_COMPLETE | S_STEP_FAILED)
#define M_Reset ANY_STATE
#define M_Get (S_INIT_MODE | S_STEP_COMPLETE | S_STEP_FAILED | S_TERMINATED)
#define M_Set (S_INSTANTIATED | S_INIT_MODE | S_STEP_COMPLETE)
#define M_FMUstate ANY_STATE
#define M_DoStep S_STEP_COMPLETE
#define M_Status (S_STEP_COMPLETE | S_STEP_FAILED | S_TERMINATED)

/* everything an FMU state holds: plain data, no pointer, so it copies and serialises bytewise */
typedef struct {
    unsigned magic;
    int phase;
    double time;
    double start_time;
    double real[N_REAL];            /* y and w are not stored: they are computed when read */
    int integer[N_INTEGER];         /* n_out, mode_out likewise */
    int boolean[N_BOOLEAN];
    int steps;
    int terminated;
    double last_successful_time;
    char s_in[ECHO_STRING_MAX];
} EchoState;

typedef struct {
    const fmi2CallbackFunctions *cb;
    char *name;
    int logging_on;
    EchoState st;
    char *s_in;                      /* ECHO_STRING_MAX bytes from the host's allocator */
    char *s_out;                     /* ECHO_PREFIX_LEN + ECHO_STRING_MAX bytes */
} Echo;

static const char *echo_categories[] = {"logStatusWarning", "logStatusDiscard",
                                        "logStatusError", "logAll"};

static void echo_log(const Echo *e, fmi2Status status, const char *category, const char *fmt,
                     ...)
{
    char message[512];
    va_list args;
    if (e == NULL || e->cb == NULL || e->cb->logger == NULL) return;
    /* errors and discards always reach the host; the rest only with logging on */
    if (status < fmi2Discard && !e->logging_on) return;
    va_start(args, fmt);
    vsnprintf(message, sizeof message, fmt, args);
    va_end(args);
    e->cb->logger(e->cb->componentEnvironment, e->name, status, category, "%s", message);
}

static int echo_allowed(Echo *e, int mask, const char *function)
{
    if (e == NULL) return 0;
    if (!(e->st.phase & mask)) {
        echo_log(e, fmi2Error, "logStatusError", "%s: Illegal call sequence.", function);
        return 0;
    }
    return 1;
}

static void echo_start_values(Echo *e)
{
    EchoState *s = &e->st;
    memset(s, 0, sizeof *s);
    s->magic = ECHO_STATE_MAGIC;
    s->phase = S_INSTANTIATED;
    s->real[VR_U] = 0.0;
    s->real[VR_BIAS] = 0.25;
    s->real[VR_GAIN] = 2.0;
    s->real[VR_STOP_TIME] = ECHO_STOP_TIME;
    s->real[VR_V] = 0.0;
    s->integer[VR_N_IN] = 0;
    s->integer[VR_MODE_IN] = 1;
    s->boolean[VR_B_IN] = 0;
    strcpy(s->s_in, "none");
    strcpy(e->s_in, s->s_in);
}

static const char *echo_real_name(fmi2ValueReference vr)
{
    static const char *names[N_REAL] = {"u", "bias", "gain", "stop_time", "y", "v", "w"};
    return vr < N_REAL ? names[vr] : "?";
}

/* ------------------------------------------------------------------ common functions */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[])
{
    Echo *e = (Echo *)c;
    size_t i, j;
    if (!echo_allowed(e, M_SetDebugLogging, "fmi2SetDebugLogging")) return fmi2Error;
    for (i = 0; i < nCategories; i++) {
        int known = 0;
        for (j = 0; j < sizeof echo_categories / sizeof echo_categories[0]; j++)
            if (categories[i] != NULL && strcmp(categories[i], echo_categories[j]) == 0)
                known = 1;
        if (!known) {
            echo_log(e, fmi2Error, "logStatusError",
                     "fmi2SetDebugLogging: unknown log category \"%s\" (known: "
                     "logStatusWarning, logStatusDiscard, logStatusError, logAll)",
                     categories[i] ? categories[i] : "(null)");
            return fmi2Error;
        }
    }
    e->logging_on = loggingOn ? 1 : 0;
    return fmi2OK;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn)
{
    Echo *e;
    (void)fmuResourceLocation;
    (void)visible;
    if (functions == NULL || functions->allocateMemory == NULL || functions->freeMemory == NULL)
        return NULL;
    if (instanceName == NULL || instanceName[0] == '\0') {
        if (functions->logger)
            functions->logger(functions->componentEnvironment, "TypedEcho", fmi2Error,
                              "logStatusError", "fmi2Instantiate: missing instance name");
        return NULL;
    }
    if (fmuType != fmi2CoSimulation) {
        if (functions->logger)
            functions->logger(functions->componentEnvironment, instanceName, fmi2Error,
                              "logStatusError",
                              "fmi2Instantiate: TypedEcho is a co-simulation FMU only; "
                              "fmuType must be fmi2CoSimulation (%d) but was %d",
                              (int)fmi2CoSimulation, (int)fmuType);
        return NULL;
    }
    if (fmuGUID == NULL || strcmp(fmuGUID, ECHO_GUID) != 0) {
        if (functions->logger)
            functions->logger(functions->componentEnvironment, instanceName, fmi2Error,
                              "logStatusError", "fmi2Instantiate: GUID must be %s but was %s",
                              ECHO_GUID, fmuGUID ? fmuGUID : "(null)");
        return NULL;
    }
    e = (Echo *)functions->allocateMemory(1, sizeof(Echo));
    if (e == NULL) return NULL;
    e->cb = functions;
    e->name = (char *)functions->allocateMemory(strlen(instanceName) + 1, 1);
    e->s_in = (char *)functions->allocateMemory(ECHO_STRING_MAX, 1);
    e->s_out = (char *)functions->allocateMemory(ECHO_PREFIX_LEN + ECHO_STRING_MAX, 1);
    if (e->name == NULL || e->s_in == NULL || e->s_out == NULL) {
        if (e->name) functions->freeMemory(e->name);
        if (e->s_in) functions->freeMemory(e->s_in);
        if (e->s_out) functions->freeMemory(e->s_out);
        functions->freeMemory(e);
        return NULL;
    }
    strcpy(e->name, instanceName);
    e->logging_on = loggingOn ? 1 : 0;
    echo_start_values(e);
    echo_log(e, fmi2OK, "logAll", "fmi2Instantiate: TypedEcho instantiated");
    return e;
}

void fmi2FreeInstance(fmi2Component c)
{
    Echo *e = (Echo *)c;
    fmi2CallbackFreeMemory release;
    if (e == NULL) return;
    release = e->cb->freeMemory;
    release(e->s_out);
    release(e->s_in);
    release(e->name);
    release(e);
}

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime)
{
    Echo *e = (Echo *)c;
    (void)toleranceDefined;
    (void)tolerance;
    if (!echo_allowed(e, M_SetupExperiment, "fmi2SetupExperiment")) return fmi2Error;
    if (stopTimeDefined && stopTime < startTime) {
        echo_log(e, fmi2Error, "logStatusError",
                 "fmi2SetupExperiment: stopTime must be >= startTime = %.17g but was %.17g",
                 startTime, stopTime);
        return fmi2Error;
    }
    e->st.start_time = startTime;
    e->st.time = startTime;
    e->st.last_successful_time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c)
{
    Echo *e = (Echo *)c;
    if (!echo_allowed(e, M_EnterInitializationMode, "fmi2EnterInitializationMode"))
        return fmi2Error;
    e->st.phase = S_INIT_MODE;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c)
{
    Echo *e = (Echo *)c;
    if (!echo_allowed(e, M_ExitInitializationMode, "fmi2ExitInitializationMode"))
        return fmi2Error;
    e->st.steps = 0;
    e->st.terminated = 0;
    e->st.time = e->st.start_time;
    e->st.last_successful_time = e->st.start_time;
    e->st.phase = S_STEP_COMPLETE;
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c)
{
    Echo *e = (Echo *)c;
    if (!echo_allowed(e, M_Terminate, "fmi2Terminate")) return fmi2Error;
    e->st.phase = S_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c)
{
    Echo *e = (Echo *)c;
    if (!echo_allowed(e, M_Reset, "fmi2Reset")) return fmi2Error;
#ifdef ECHO_RESET_FAILS
    echo_log(e, fmi2Error, "logStatusError", "fmi2Reset: this build cannot reset");
    return fmi2Error;
#endif
    echo_start_values(e);
    return fmi2OK;
}

/* ------------------------------------------------------------------ getting values */

static double echo_y(const EchoState *s)
{
    return s->real[VR_GAIN] * s->real[VR_U] + s->real[VR_BIAS];
}

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[])
{
    Echo *e = (Echo *)c;
    size_t i;
    if (!echo_allowed(e, M_Get, "fmi2GetReal")) return fmi2Error;
    if (nvr > 0 && (vr == NULL || value == NULL)) return fmi2Error;
    for (i = 0; i < nvr; i++) {
        switch (vr[i]) {
        case VR_Y: value[i] = echo_y(&e->st); break;
        case VR_W: value[i] = e->st.real[VR_V]; break;
        case VR_U: case VR_BIAS: case VR_GAIN: case VR_STOP_TIME: case VR_V:
            value[i] = e->st.real[vr[i]];
            break;
        default:
            echo_log(e, fmi2Error, "logStatusError",
                     "fmi2GetReal: unknown value reference %u (Real value references are "
                     "0 to %d)", (unsigned)vr[i], N_REAL - 1);
            return fmi2Error;
        }
    }
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[])
{
    Echo *e = (Echo *)c;
    size_t i;
    if (!echo_allowed(e, M_Get, "fmi2GetInteger")) return fmi2Error;
    if (nvr > 0 && (vr == NULL || value == NULL)) return fmi2Error;
    for (i = 0; i < nvr; i++) {
        switch (vr[i]) {
        case VR_N_IN: value[i] = e->st.integer[VR_N_IN]; break;
        case VR_N_OUT: value[i] = e->st.integer[VR_N_IN] + 1; break;
        case VR_STEPS: value[i] = e->st.steps; break;
        case VR_MODE_IN: value[i] = e->st.integer[VR_MODE_IN]; break;
        case VR_MODE_OUT:
            value[i] = ((e->st.integer[VR_MODE_IN] - 1 + e->st.steps) % 3) + 1;
            break;
        default:
            echo_log(e, fmi2Error, "logStatusError",
                     "fmi2GetInteger: unknown value reference %u (Integer and Enumeration "
                     "value references are 0 to %d)", (unsigned)vr[i], N_INTEGER - 1);
            return fmi2Error;
        }
    }
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[])
{
    Echo *e = (Echo *)c;
    size_t i;
    if (!echo_allowed(e, M_Get, "fmi2GetBoolean")) return fmi2Error;
    if (nvr > 0 && (vr == NULL || value == NULL)) return fmi2Error;
    for (i = 0; i < nvr; i++) {
        switch (vr[i]) {
        case VR_B_IN: value[i] = e->st.boolean[VR_B_IN] ? fmi2True : fmi2False; break;
        case VR_B_OUT: value[i] = e->st.boolean[VR_B_IN] ? fmi2False : fmi2True; break;
        default:
            echo_log(e, fmi2Error, "logStatusError",
                     "fmi2GetBoolean: unknown value reference %u (Boolean value references "
                     "are 0 to %d)", (unsigned)vr[i], N_BOOLEAN - 1);
            return fmi2Error;
        }
    }
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[])
{
    Echo *e = (Echo *)c;
    size_t i;
    if (!echo_allowed(e, M_Get, "fmi2GetString")) return fmi2Error;
    if (nvr > 0 && (vr == NULL || value == NULL)) return fmi2Error;
    for (i = 0; i < nvr; i++) {
        switch (vr[i]) {
        case VR_S_IN: value[i] = e->s_in; break;
        case VR_S_OUT:
            memcpy(e->s_out, ECHO_PREFIX, ECHO_PREFIX_LEN);
            strcpy(e->s_out + ECHO_PREFIX_LEN, e->s_in);
            value[i] = e->s_out;
            break;
        default:
            echo_log(e, fmi2Error, "logStatusError",
                     "fmi2GetString: unknown value reference %u (String value references are "
                     "0 to %d)", (unsigned)vr[i], N_STRING - 1);
            return fmi2Error;
        }
    }
    return fmi2OK;
}

/* ------------------------------------------------------------------ setting values */

/* Inputs may be set in every state of M_Set; the fixed parameters only before
 * fmi2ExitInitializationMode; outputs never (FMI 2.0.4 section 4.2.4). */
static int echo_settable(Echo *e, const char *function, const char *name, int is_input)
{
    if (is_input) return 1;
    if (e->st.phase & (S_INSTANTIATED | S_INIT_MODE)) return 1;
    echo_log(e, fmi2Error, "logStatusError",
             "%s: %s is a fixed parameter: it can be set only before "
             "fmi2ExitInitializationMode", function, name);
    return 0;
}

static void echo_not_settable(Echo *e, const char *function, unsigned vr)
{
    echo_log(e, fmi2Error, "logStatusError",
             "%s: value reference %u is not an input or a parameter of TypedEcho", function, vr);
}

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[])
{
    Echo *e = (Echo *)c;
    size_t i;
    if (!echo_allowed(e, M_Set, "fmi2SetReal")) return fmi2Error;
    if (nvr > 0 && (vr == NULL || value == NULL)) return fmi2Error;
    for (i = 0; i < nvr; i++) {
        switch (vr[i]) {
        case VR_U: case VR_BIAS: case VR_V:
            e->st.real[vr[i]] = value[i];
            break;
        case VR_GAIN: case VR_STOP_TIME:
            if (!echo_settable(e, "fmi2SetReal", echo_real_name(vr[i]), 0)) return fmi2Error;
            e->st.real[vr[i]] = value[i];
            break;
        default:
            echo_not_settable(e, "fmi2SetReal", (unsigned)vr[i]);
            return fmi2Error;
        }
    }
    return fmi2OK;
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[])
{
    Echo *e = (Echo *)c;
    size_t i;
    if (!echo_allowed(e, M_Set, "fmi2SetInteger")) return fmi2Error;
    if (nvr > 0 && (vr == NULL || value == NULL)) return fmi2Error;
    for (i = 0; i < nvr; i++) {
        switch (vr[i]) {
        case VR_N_IN:
            e->st.integer[VR_N_IN] = value[i];
            break;
        case VR_MODE_IN:
            if (value[i] < 1 || value[i] > 3) {
                echo_log(e, fmi2Error, "logStatusError",
                         "fmi2SetInteger: mode_in is an Enumeration of type Mode; it must be "
                         "1 (off), 2 (on) or 3 (boost) but was %d", (int)value[i]);
                return fmi2Error;
            }
            e->st.integer[VR_MODE_IN] = value[i];
            break;
        default:
            echo_not_settable(e, "fmi2SetInteger", (unsigned)vr[i]);
            return fmi2Error;
        }
    }
    return fmi2OK;
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[])
{
    Echo *e = (Echo *)c;
    size_t i;
    if (!echo_allowed(e, M_Set, "fmi2SetBoolean")) return fmi2Error;
    if (nvr > 0 && (vr == NULL || value == NULL)) return fmi2Error;
    for (i = 0; i < nvr; i++) {
        if (vr[i] != VR_B_IN) {
            echo_not_settable(e, "fmi2SetBoolean", (unsigned)vr[i]);
            return fmi2Error;
        }
        e->st.boolean[VR_B_IN] = value[i] ? 1 : 0;
    }
    return fmi2OK;
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[])
{
    Echo *e = (Echo *)c;
    size_t i, n;
    if (!echo_allowed(e, M_Set, "fmi2SetString")) return fmi2Error;
    if (nvr > 0 && (vr == NULL || value == NULL)) return fmi2Error;
    for (i = 0; i < nvr; i++) {
        if (vr[i] != VR_S_IN) {
            echo_not_settable(e, "fmi2SetString", (unsigned)vr[i]);
            return fmi2Error;
        }
        if (value[i] == NULL) {
            echo_log(e, fmi2Error, "logStatusError", "fmi2SetString: s_in must not be NULL");
            return fmi2Error;
        }
        n = strlen(value[i]);
        if (n >= ECHO_STRING_MAX) {
            echo_log(e, fmi2Error, "logStatusError",
                     "fmi2SetString: s_in holds at most %d characters but the value has %lu",
                     ECHO_STRING_MAX - 1, (unsigned long)n);
            return fmi2Error;
        }
        memcpy(e->s_in, value[i], n + 1);
        memcpy(e->st.s_in, value[i], n + 1);
    }
    return fmi2OK;
}

/* ------------------------------------------------------------------ FMU state */

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    Echo *e = (Echo *)c;
    EchoState *copy;
    if (!echo_allowed(e, M_FMUstate, "fmi2GetFMUstate")) return fmi2Error;
    if (FMUstate == NULL) return fmi2Error;
    copy = (EchoState *)*FMUstate;
    if (copy == NULL) {
        copy = (EchoState *)e->cb->allocateMemory(1, sizeof(EchoState));
        if (copy == NULL) {
            echo_log(e, fmi2Error, "logStatusError", "fmi2GetFMUstate: out of memory");
            return fmi2Error;
        }
    }
    *copy = e->st;
    *FMUstate = copy;
    return fmi2OK;
}

static fmi2Status echo_restore(Echo *e, const EchoState *s, const char *function)
{
    if (s->magic != ECHO_STATE_MAGIC) {
        echo_log(e, fmi2Error, "logStatusError", "%s: not a state of TypedEcho", function);
        return fmi2Error;
    }
    e->st = *s;
    e->st.s_in[ECHO_STRING_MAX - 1] = '\0';
    strcpy(e->s_in, e->st.s_in);
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate)
{
    Echo *e = (Echo *)c;
    if (!echo_allowed(e, M_FMUstate, "fmi2SetFMUstate")) return fmi2Error;
    if (FMUstate == NULL) {
        echo_log(e, fmi2Error, "logStatusError", "fmi2SetFMUstate: the state is NULL");
        return fmi2Error;
    }
    return echo_restore(e, (const EchoState *)FMUstate, "fmi2SetFMUstate");
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate)
{
    Echo *e = (Echo *)c;
    if (!echo_allowed(e, M_FMUstate, "fmi2FreeFMUstate")) return fmi2Error;
    if (FMUstate == NULL) return fmi2Error;
    if (*FMUstate != NULL) e->cb->freeMemory(*FMUstate);
    *FMUstate = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size)
{
    Echo *e = (Echo *)c;
    (void)FMUstate;
    if (!echo_allowed(e, M_FMUstate, "fmi2SerializedFMUstateSize")) return fmi2Error;
    if (size == NULL) return fmi2Error;
    *size = sizeof(EchoState);
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate,
                                 fmi2Byte serializedState[], size_t size)
{
    Echo *e = (Echo *)c;
    if (!echo_allowed(e, M_FMUstate, "fmi2SerializeFMUstate")) return fmi2Error;
    if (FMUstate == NULL || serializedState == NULL || size < sizeof(EchoState)) {
        echo_log(e, fmi2Error, "logStatusError",
                 "fmi2SerializeFMUstate: needs a state and a buffer of %lu bytes (got %lu)",
                 (unsigned long)sizeof(EchoState), (unsigned long)size);
        return fmi2Error;
    }
    memcpy(serializedState, FMUstate, sizeof(EchoState));
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[],
                                   size_t size, fmi2FMUstate *FMUstate)
{
    Echo *e = (Echo *)c;
    EchoState *copy;
    if (!echo_allowed(e, M_FMUstate, "fmi2DeSerializeFMUstate")) return fmi2Error;
    if (serializedState == NULL || FMUstate == NULL || size != sizeof(EchoState)) {
        echo_log(e, fmi2Error, "logStatusError",
                 "fmi2DeSerializeFMUstate: a serialized TypedEcho state has %lu bytes but "
                 "this one has %lu", (unsigned long)sizeof(EchoState), (unsigned long)size);
        return fmi2Error;
    }
    copy = (EchoState *)e->cb->allocateMemory(1, sizeof(EchoState));
    if (copy == NULL) return fmi2Error;
    memcpy(copy, serializedState, sizeof(EchoState));
    if (copy->magic != ECHO_STATE_MAGIC) {
        e->cb->freeMemory(copy);
        echo_log(e, fmi2Error, "logStatusError",
                 "fmi2DeSerializeFMUstate: the bytes are not a serialized TypedEcho state");
        return fmi2Error;
    }
    copy->s_in[ECHO_STRING_MAX - 1] = '\0';
    *FMUstate = copy;
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown[],
                                        size_t nUnknown, const fmi2ValueReference vKnown[],
                                        size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[])
{
    Echo *e = (Echo *)c;
    (void)vUnknown; (void)nUnknown; (void)vKnown; (void)nKnown; (void)dvKnown; (void)dvUnknown;
    echo_log(e, fmi2Error, "logStatusError", "fmi2GetDirectionalDerivative: not provided "
             "(providesDirectionalDerivative is false)");
    return fmi2Error;
}

/* ------------------------------------------------------------------ co-simulation */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                       size_t nvr, const fmi2Integer order[],
                                       const fmi2Real value[])
{
    Echo *e = (Echo *)c;
    (void)vr; (void)nvr; (void)order; (void)value;
    echo_log(e, fmi2Error, "logStatusError",
             "fmi2SetRealInputDerivatives: not supported (canInterpolateInputs is false)");
    return fmi2Error;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[],
                                        fmi2Real value[])
{
    Echo *e = (Echo *)c;
    (void)vr; (void)nvr; (void)order; (void)value;
    echo_log(e, fmi2Error, "logStatusError",
             "fmi2GetRealOutputDerivatives: not supported (maxOutputDerivativeOrder is 0)");
    return fmi2Error;
}

fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize,
                      fmi2Boolean noSetFMUStatePriorToCurrentPoint)
{
    Echo *e = (Echo *)c;
    double t = currentCommunicationPoint;
    double tol;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (!echo_allowed(e, M_DoStep, "fmi2DoStep")) return fmi2Error;
    tol = ECHO_TIME_EPS * (1.0 + (e->st.time < 0 ? -e->st.time : e->st.time));
    if (t - e->st.time > tol || e->st.time - t > tol) {
        echo_log(e, fmi2Error, "logStatusError",
                 "fmi2DoStep: currentCommunicationPoint must be the time reached, %.17g, but "
                 "was %.17g", e->st.time, t);
        return fmi2Error;
    }
    if (!(communicationStepSize > 0.0)) {
        echo_log(e, fmi2Error, "logStatusError",
                 "fmi2DoStep: communicationStepSize must be > 0 but was %.17g",
                 communicationStepSize);
        return fmi2Error;
    }
    if (t >= e->st.real[VR_STOP_TIME] - ECHO_TIME_EPS) {
        e->st.terminated = 1;
        e->st.last_successful_time = t;
        e->st.phase = S_STEP_FAILED;
        echo_log(e, fmi2Discard, "logStatusDiscard",
                 "fmi2DoStep: stop_time = %.17g reached at t = %.17g: TypedEcho terminates "
                 "itself", e->st.real[VR_STOP_TIME], t);
        return fmi2Discard;
    }
    e->st.time = t + communicationStepSize;
    e->st.last_successful_time = e->st.time;
    e->st.steps += 1;
    return fmi2OK;
}

fmi2Status fmi2CancelStep(fmi2Component c)
{
    Echo *e = (Echo *)c;
    echo_log(e, fmi2Error, "logStatusError",
             "fmi2CancelStep: TypedEcho steps synchronously; there is no step to cancel");
    return fmi2Error;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value)
{
    Echo *e = (Echo *)c;
    (void)value;
    if (!echo_allowed(e, M_Status, "fmi2GetStatus")) return fmi2Error;
    echo_log(e, fmi2Error, "logStatusError",
             "fmi2GetStatus: status kind %d is not provided (TypedEcho steps synchronously)",
             (int)s);
    return fmi2Error;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value)
{
    Echo *e = (Echo *)c;
    if (!echo_allowed(e, M_Status, "fmi2GetRealStatus")) return fmi2Error;
    if (s != fmi2LastSuccessfulTime || value == NULL) {
        echo_log(e, fmi2Error, "logStatusError",
                 "fmi2GetRealStatus: only fmi2LastSuccessfulTime (%d) is provided, not %d",
                 (int)fmi2LastSuccessfulTime, (int)s);
        return fmi2Error;
    }
    *value = e->st.last_successful_time;
    return fmi2OK;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value)
{
    Echo *e = (Echo *)c;
    (void)value;
    if (!echo_allowed(e, M_Status, "fmi2GetIntegerStatus")) return fmi2Error;
    echo_log(e, fmi2Error, "logStatusError",
             "fmi2GetIntegerStatus: status kind %d is not provided", (int)s);
    return fmi2Error;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value)
{
    Echo *e = (Echo *)c;
    if (!echo_allowed(e, M_Status, "fmi2GetBooleanStatus")) return fmi2Error;
    if (s != fmi2Terminated || value == NULL) {
        echo_log(e, fmi2Error, "logStatusError",
                 "fmi2GetBooleanStatus: only fmi2Terminated (%d) is provided, not %d",
                 (int)fmi2Terminated, (int)s);
        return fmi2Error;
    }
    *value = e->st.terminated ? fmi2True : fmi2False;
    return fmi2OK;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value)
{
    Echo *e = (Echo *)c;
    (void)value;
    if (!echo_allowed(e, M_Status, "fmi2GetStringStatus")) return fmi2Error;
    echo_log(e, fmi2Error, "logStatusError",
             "fmi2GetStringStatus: status kind %d is not provided", (int)s);
    return fmi2Error;
}
