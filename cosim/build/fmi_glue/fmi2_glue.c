/* fmi2_glue.c: the FMI 2.0 co-simulation interface of the native FMUs of mr-suspension-cosim.
 *
 * Written once for the four models (VehiclePlant, MRDamper, SuspensionController,
 * RoadPlayback); a model implements mr_model.h and holds no FMI symbol, this file holds no
 * physics. It is compiled with the model's files and the model's generated mr_variables.h.
 *
 * What it does, to the FMI 2.0.4 standard (section numbers of that document):
 * - the calling sequence of co-simulation (4.2.4): every function checks the state the
 *   instance is in; a call the standard does not allow there returns fmi2Error and logs
 *   why, but fmi2DoStep, which returns fmi2Discard (the step is not taken; see
 *   fmi2DoStep), as the Python twins' fmi2DoStep does. A refused call changes nothing,
 *   so the instance stays usable;
 * - value storage and checks: an unknown value reference, a variable of another type, a
 *   value that is not finite or lies outside the declared min/max, an output set, a fixed
 *   parameter set after initialisation: fmi2Error with a message that names the variable,
 *   the allowed range and the value. The physics' own parameter bounds are checked at
 *   fmi2ExitInitializationMode with the messages of the Python twins;
 * - parameters that cannot be used together (each inside its range): logged at once, and
 *   every fmi2DoStep after initialisation is refused with fmi2Discard and the reason, as
 *   the Python twins do (see fmi2ExitInitializationMode);
 * - logging (2.1.5, 2.2.4): the categories logStatusWarning, logStatusDiscard,
 *   logStatusError, logStatusFatal (on from the start, so that a host always hears why a
 *   call failed), logCalls (a trace of the calls, off until fmi2SetDebugLogging switches
 *   it on: a host that instantiates with loggingOn = true to hear the errors does not pay
 *   for a message per step) and logAll; the host's allocateMemory and
 *   freeMemory are used for all memory;
 * - the whole FMU state (2.1.8): fmi2GetFMUstate, fmi2SetFMUstate, fmi2FreeFMUstate and
 *   their serialization; fmi2Reset;
 * - any number of instances in one process: no global mutable data.
 *
 * Functions are exported without a prefix, as a binary FMU's must be. To link several
 * source-code FMUs statically into one program, compile each with FMI2_FUNCTION_PREFIX
 * defined as its model identifier and an underscore (-DFMI2_FUNCTION_PREFIX=MRDamper_,
 * FMI 2.0.4 section 2.3): then every fmi2 function is MRDamper_fmi2..., nothing is
 * exported, and the few other external symbols (mr_model.h) carry the prefix too.
 *
 * C99; libc and libm only.
 */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#define MR_VARIABLE_TABLE
#include "mr_variables.h"

/* ------------------------------------------------------------------------------------- */
/* the instance                                                                           */
/* ------------------------------------------------------------------------------------- */

enum { LOG_WARNING, LOG_DISCARD, LOG_ERROR, LOG_FATAL, LOG_CALLS, N_LOG };
static const char *const LOG_NAMES[N_LOG] = {
    "logStatusWarning", "logStatusDiscard", "logStatusError", "logStatusFatal", "logCalls"};

/* What an FMU state holds besides the model's own state. */
typedef struct {
    double start_time;
    double time;
    int phase;
    int parameters_changed;
    int outputs_stale;
    /* the error that made the model's initialisation fail: every fmi2DoStep is refused
     * with it while it stands (until fmi2Reset), as the Python twins' ErrorLatch does */
    char refusal[1024];
} glue_scalars;

typedef struct {
    mr_instance m;               /* first: the model sees this */
    fmi2CallbackFunctions cb;
    char *name;
    char *resource_dir;
    int log_on[N_LOG];
    int outputs_stale;
    char last_error[1024]; /* an error is logged once while it stands (see vlog) */
    char refusal[1024];    /* see glue_scalars */
    char standing[1024];   /* the model's error while initialising: logged once, as the
                            * Python twins' ErrorLatch.report logs, until the outputs can
                            * be computed again */
    double values[MR_N_VARIABLES];
} instance;

/* An FMU state: a header that identifies it, then the values, the glue's scalars and the
 * model's state; serialized as these bytes. */
#define STATE_MAGIC 0x4d525343u /* "MRSC" */
typedef struct {
    unsigned int magic;
    unsigned int n_variables;
    unsigned long model_state_size;
    char guid[48];
} state_header;

typedef struct {
    state_header header;
    glue_scalars scalars;
    double values[MR_N_VARIABLES];
    /* followed by mr_model_state_size bytes of model state */
} fmu_state;

static size_t fmu_state_size(void) {
    return sizeof(fmu_state) + mr_model_state_size;
}

static const char *phase_name(mr_phase phase) {
    switch (phase) {
    case MR_INSTANTIATED: return "instantiated";
    case MR_INITIALISING: return "in initialization mode";
    case MR_STEPPING: return "stepping";
    case MR_TERMINATED: return "terminated";
    }
    return "in an unknown state";
}

/* ------------------------------------------------------------------------------------- */
/* logging and formatting                                                                 */
/* ------------------------------------------------------------------------------------- */

static fmi2Status to_fmi2(mr_status s) {
    switch (s) {
    case MR_OK: return fmi2OK;
    case MR_WARNING: return fmi2Warning;
    case MR_DISCARD: return fmi2Discard;
    case MR_ERROR: return fmi2Error;
    }
    return fmi2Error;
}

static void vlog(instance *I, fmi2Status status, int category, const char *format, va_list ap) {
    char text[1024], escaped[2048];
    size_t i, j;
    if (I == NULL) return;
    if (status >= fmi2Error) { /* kept whether logged or not: it may become the refusal */
        vsnprintf(text, sizeof text, format, ap);
        /* the same error again, with no successful change in between (a host that reads
         * the outputs of a controller with bad parameters once per variable): once */
        if (strcmp(text, I->last_error) == 0 || strcmp(text, I->standing) == 0) return;
        strcpy(I->last_error, text);
        if (I->cb.logger == NULL || !I->log_on[category]) return;
    } else {
        if (I->cb.logger == NULL || !I->log_on[category]) return;
        vsnprintf(text, sizeof text, format, ap);
    }
    /* the logger takes a printf format: pass the text with every '%' doubled */
    for (i = 0, j = 0; text[i] != '\0' && j + 2 < sizeof escaped; i++) {
        if (text[i] == '%') escaped[j++] = '%';
        escaped[j++] = text[i];
    }
    escaped[j] = '\0';
    I->cb.logger(I->cb.componentEnvironment, I->name, status, LOG_NAMES[category], escaped);
}

static int category_of(fmi2Status status) {
    switch (status) {
    case fmi2Warning: return LOG_WARNING;
    case fmi2Discard: return LOG_DISCARD;
    case fmi2Error: return LOG_ERROR;
    case fmi2Fatal: return LOG_FATAL;
    default: return LOG_CALLS;
    }
}

static void log_status(instance *I, fmi2Status status, const char *format, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;

static void log_status(instance *I, fmi2Status status, const char *format, ...) {
    va_list ap;
    va_start(ap, format);
    vlog(I, status, category_of(status), format, ap);
    va_end(ap);
}

void mr_log(mr_instance *m, mr_status status, const char *format, ...) {
    va_list ap;
    fmi2Status s = to_fmi2(status);
    va_start(ap, format);
    vlog((instance *)m->glue, s, category_of(s), format, ap);
    va_end(ap);
}

const char *mr_repr(char *buf, double x) {
    /* Python's repr(float): the shortest digits that read back as x (David Gay's rule),
     * written in fixed notation for decimal exponents -4 <= e < 16, else as d.ddde+XX */
    char digits[40];
    int precision, exponent, n_digits, k, pos = 0;
    const char *mantissa_end;
    if (x != x) { strcpy(buf, "nan"); return buf; }
    if (isinf(x)) { strcpy(buf, x > 0 ? "inf" : "-inf"); return buf; }
    if (x == 0.0) { strcpy(buf, signbit(x) ? "-0.0" : "0.0"); return buf; }
    for (precision = 1; precision <= 17; precision++) {
        snprintf(digits, sizeof digits, "%.*e", precision - 1, x);
        if (strtod(digits, NULL) == x) break;
    }
    /* digits: [-]d[.ddd]e[+-]XX */
    mantissa_end = strchr(digits, 'e');
    exponent = atoi(mantissa_end + 1);
    {
        char raw[24];
        const char *p = digits;
        n_digits = 0;
        if (*p == '-') { buf[pos++] = '-'; p++; }
        for (; p < mantissa_end; p++)
            if (*p >= '0' && *p <= '9') raw[n_digits++] = *p;
        while (n_digits > 1 && raw[n_digits - 1] == '0') n_digits--;
        raw[n_digits] = '\0';
        if (exponent >= -4 && exponent < 16) {
            if (exponent < 0) {
                buf[pos++] = '0';
                buf[pos++] = '.';
                for (k = 0; k < -exponent - 1; k++) buf[pos++] = '0';
                for (k = 0; k < n_digits; k++) buf[pos++] = raw[k];
            } else {
                for (k = 0; k <= exponent; k++) buf[pos++] = k < n_digits ? raw[k] : '0';
                buf[pos++] = '.';
                if (n_digits > exponent + 1)
                    for (k = exponent + 1; k < n_digits; k++) buf[pos++] = raw[k];
                else
                    buf[pos++] = '0';
            }
            buf[pos] = '\0';
        } else {
            buf[pos++] = raw[0];
            if (n_digits > 1) {
                buf[pos++] = '.';
                for (k = 1; k < n_digits; k++) buf[pos++] = raw[k];
            }
            char tail[16];
            snprintf(tail, sizeof tail, "e%c%02d", exponent < 0 ? '-' : '+', abs(exponent));
            buf[pos] = '\0';
            strcat(buf, tail);
        }
    }
    return buf;
}

void *mr_alloc(mr_instance *m, size_t size) {
    instance *I = (instance *)m->glue;
    return I->cb.allocateMemory(1, size);
}

void mr_free(mr_instance *m, void *p) {
    instance *I = (instance *)m->glue;
    if (p != NULL) I->cb.freeMemory(p);
}

/* ------------------------------------------------------------------------------------- */
/* checks shared by the functions                                                         */
/* ------------------------------------------------------------------------------------- */

enum {
    S_INSTANTIATED = 1 << MR_INSTANTIATED,
    S_INITIALISING = 1 << MR_INITIALISING,
    S_STEPPING = 1 << MR_STEPPING,
    S_TERMINATED = 1 << MR_TERMINATED,
    S_ANY = S_INSTANTIATED | S_INITIALISING | S_STEPPING | S_TERMINATED
};

/* the states in which the standard allows each call (FMI 2.0.4, 4.2.4, co-simulation) */
#define ALLOWED_SetDebugLogging S_ANY
#define ALLOWED_SetupExperiment S_INSTANTIATED
#define ALLOWED_EnterInitializationMode S_INSTANTIATED
#define ALLOWED_ExitInitializationMode S_INITIALISING
#define ALLOWED_Terminate S_STEPPING
#define ALLOWED_Reset S_ANY
#define ALLOWED_Get (S_INITIALISING | S_STEPPING | S_TERMINATED)
#define ALLOWED_Set (S_INSTANTIATED | S_INITIALISING | S_STEPPING)
#define ALLOWED_FMUstate S_ANY
#define ALLOWED_DoStep S_STEPPING

static const char *allowed_text(int mask) {
    switch (mask) {
    case S_INSTANTIATED: return "only after fmi2Instantiate or fmi2Reset, before initialisation";
    case S_INITIALISING: return "only in initialization mode";
    case S_STEPPING: return "only after fmi2ExitInitializationMode and before fmi2Terminate";
    case ALLOWED_Get: return "only from fmi2EnterInitializationMode on";
    case ALLOWED_Set: return "only before fmi2Terminate";
    default: return "not in this state";
    }
}

/* NULL, or the instance if the call is allowed in its state (else logs and returns NULL) */
static instance *checked(fmi2Component c, const char *function, int allowed) {
    instance *I = (instance *)c;
    if (I == NULL) return NULL;
    if (!((1 << I->m.phase) & allowed)) {
        log_status(I, fmi2Error, "%s refused: the instance is %s; %s is allowed %s", function,
                   phase_name(I->m.phase), function, allowed_text(allowed));
        return NULL;
    }
    return I;
}

static int check_arrays(instance *I, const char *function, size_t nvr,
                        const fmi2ValueReference vr[], const void *value) {
    if (nvr > 0 && (vr == NULL || value == NULL)) {
        log_status(I, fmi2Error, "%s: %s must not be NULL when nvr = %lu", function,
                   vr == NULL ? "vr" : "value", (unsigned long)nvr);
        return 0;
    }
    return 1;
}

static const char *type_name(mr_type t) {
    return t == MR_REAL ? "Real" : t == MR_INTEGER ? "Integer" : "Boolean";
}

/* the variable of vr if it exists and has type t, else logs and returns NULL */
static const mr_variable *lookup(instance *I, const char *function, fmi2ValueReference vr,
                                 mr_type t) {
    const mr_variable *var;
    if (vr >= MR_N_VARIABLES) {
        log_status(I, fmi2Error, "%s: unknown value reference %u (%s has 0 to %d)", function,
                   (unsigned)vr, MR_MODEL_NAME, MR_N_VARIABLES - 1);
        return NULL;
    }
    var = &mr_variables[vr];
    if (var->type != t) {
        log_status(I, fmi2Error, "%s: %s (value reference %u) is a %s variable, not a %s",
                   function, var->name, (unsigned)vr, type_name(var->type), type_name(t));
        return NULL;
    }
    return var;
}

static int settable(instance *I, const char *function, const mr_variable *var) {
    if (var->causality == MR_OUTPUT || var->causality == MR_LOCAL) {
        log_status(I, fmi2Error, "%s: %s is an %s; only parameters and inputs can be set",
                   function, var->name, var->causality == MR_OUTPUT ? "output" : "local");
        return 0;
    }
    if (var->causality == MR_PARAMETER && I->m.phase == MR_STEPPING) {
        log_status(I, fmi2Error, "%s: %s is a fixed parameter; it can be set only before "
                   "fmi2ExitInitializationMode", function, var->name);
        return 0;
    }
    return 1;
}

static void format_value(char *buf, mr_type t, double x) {
    if (t == MR_REAL) mr_repr(buf, x);
    else snprintf(buf, 32, "%.0f", x);
}

static int physics_bounds_hold(const mr_variable *var, double x) {
    return isfinite(x) && (var->lo_strict ? x > var->lo : x >= var->lo) && x <= var->hi;
}

static void log_physics_bounds(instance *I, const mr_variable *var, double x) {
    char lo[32], hi[32], value[32];
    snprintf(lo, sizeof lo, "%g", var->lo);
    snprintf(hi, sizeof hi, "%g", var->hi);
    log_status(I, fmi2Error, "%s must be %s %s %s and <= %s %s but was %s", var->name,
               var->lo_strict ? ">" : ">=", lo, var->unit, hi, var->unit, mr_repr(value, x));
}

/* 1 if x may be stored in var, else logs and returns 0 */
static int in_range(instance *I, const char *function, const mr_variable *var, double x) {
    char value[32], lo[32], hi[32];
    if (var->type == MR_REAL && !isfinite(x)) {
        log_status(I, fmi2Error, "%s must be a finite number but was %s", var->name,
                   mr_repr(value, x));
        return 0;
    }
    if (var->checked && !physics_bounds_hold(var, x)) {
        /* the declared range is the physics' range: the Python twin's message */
        log_physics_bounds(I, var, x);
        return 0;
    }
    if ((var->has_min && x < var->min) || (var->has_max && x > var->max)) {
        format_value(value, var->type, x);
        format_value(lo, var->type, var->min);
        format_value(hi, var->type, var->max);
        if (var->has_min && var->has_max)
            log_status(I, fmi2Error, "%s: %s must be in [%s, %s] but was %s", function,
                       var->name, lo, hi, value);
        else if (var->has_min)
            log_status(I, fmi2Error, "%s: %s must be >= %s but was %s", function, var->name,
                       lo, value);
        else
            log_status(I, fmi2Error, "%s: %s must be <= %s but was %s", function, var->name,
                       hi, value);
        return 0;
    }
    return 1;
}

static void store(instance *I, fmi2ValueReference vr, double x) {
    I->last_error[0] = '\0';
    I->values[vr] = x;
    I->outputs_stale = 1;
    if (mr_variables[vr].causality == MR_PARAMETER) I->m.parameters_changed = 1;
}

static fmi2Status refresh_outputs(instance *I, const char *function) {
    if (I->outputs_stale) {
        mr_status s = mr_model_outputs(&I->m);
        (void)function;
        /* parameters the model cannot use, found while initialising: the reason is logged
         * and the outputs are those that stand; fmi2ExitInitializationMode checks again and
         * a failure there refuses every step (the Python twins' answer: see there) */
        if (s >= MR_ERROR) {
            if (I->m.phase != MR_INITIALISING) return fmi2Error;
            if (I->standing[0] == '\0') strcpy(I->standing, I->last_error);
            return fmi2OK;
        }
        I->standing[0] = '\0';
        I->outputs_stale = 0;
    }
    return fmi2OK;
}

/* the physics bounds of the parameters, with the Python twins' message (a value can only
 * be outside them here if an FMU state of another build was restored) */
static int parameters_in_bounds(instance *I) {
    int ok = 1, k;
    for (k = 0; k < MR_N_VARIABLES; k++) {
        const mr_variable *var = &mr_variables[k];
        if (!var->checked || physics_bounds_hold(var, I->values[k])) continue;
        log_physics_bounds(I, var, I->values[k]);
        ok = 0;
    }
    return ok;
}

static void start_values(instance *I) {
    int k;
    I->last_error[0] = '\0';
    I->refusal[0] = '\0';
    I->standing[0] = '\0';
    for (k = 0; k < MR_N_VARIABLES; k++) I->values[k] = mr_variables[k].start;
    I->m.start_time = 0.0;
    I->m.time = 0.0;
    I->m.phase = MR_INSTANTIATED;
    I->m.parameters_changed = 1;
    I->outputs_stale = 1;
    memset(I->m.state, 0, mr_model_state_size);
    mr_model_reset(&I->m);
}

/* ------------------------------------------------------------------------------------- */
/* inquiry, logging, creation and destruction (FMI 2.0.4, 2.1.4 to 2.1.6)                 */
/* ------------------------------------------------------------------------------------- */

const char *fmi2GetTypesPlatform(void) { return fmi2TypesPlatform; }

const char *fmi2GetVersion(void) { return fmi2Version; }

fmi2Status fmi2SetDebugLogging(fmi2Component c, fmi2Boolean loggingOn, size_t nCategories,
                               const fmi2String categories[]) {
    instance *I = checked(c, "fmi2SetDebugLogging", ALLOWED_SetDebugLogging);
    size_t i;
    int k, on = loggingOn ? 1 : 0;
    if (I == NULL) return fmi2Error;
    if (nCategories == 0) {
        for (k = 0; k < N_LOG; k++) I->log_on[k] = on;
        return fmi2OK;
    }
    if (categories == NULL) {
        log_status(I, fmi2Error, "fmi2SetDebugLogging: categories must not be NULL when "
                   "nCategories = %lu", (unsigned long)nCategories);
        return fmi2Error;
    }
    for (i = 0; i < nCategories; i++) {
        int found = 0;
        if (categories[i] != NULL && strcmp(categories[i], "logAll") == 0) {
            for (k = 0; k < N_LOG; k++) I->log_on[k] = on;
            continue;
        }
        for (k = 0; k < N_LOG; k++)
            if (categories[i] != NULL && strcmp(categories[i], LOG_NAMES[k]) == 0) {
                I->log_on[k] = on;
                found = 1;
            }
        if (!found) {
            I->log_on[LOG_ERROR] = 1;
            log_status(I, fmi2Error, "fmi2SetDebugLogging: unknown log category \"%s\"; the "
                       "categories are logStatusWarning, logStatusDiscard, logStatusError, "
                       "logStatusFatal, logCalls and logAll",
                       categories[i] == NULL ? "(null)" : categories[i]);
            return fmi2Error;
        }
    }
    return fmi2OK;
}

/* fmuResourceLocation is a URI (RFC 3986): file:///C:/x, file:/x, file://localhost/x; the
 * path, percent-decoded, or NULL if it is not a file URI */
static char *resource_path(const fmi2CallbackFunctions *cb, const char *uri) {
    const char *p;
    char *path, *out;
    if (uri == NULL || strncmp(uri, "file:", 5) != 0) return NULL;
    p = uri + 5;
    if (strncmp(p, "//localhost/", 12) == 0) p += 11;
    else if (strncmp(p, "///", 3) == 0) p += 2;
    else if (strncmp(p, "//", 2) == 0) return NULL; /* a remote host */
    /* "/C:/x" is a Windows drive path */
    if (p[0] == '/' && p[1] != '\0' && p[2] == ':') p++;
    path = (char *)cb->allocateMemory(strlen(p) + 1, 1);
    if (path == NULL) return NULL;
    for (out = path; *p != '\0'; p++) {
        if (*p == '%' && p[1] != '\0' && p[2] != '\0') {
            char hex[3];
            hex[0] = p[1];
            hex[1] = p[2];
            hex[2] = '\0';
            *out++ = (char)strtol(hex, NULL, 16);
            p += 2;
        } else {
            *out++ = *p;
        }
    }
    *out = '\0';
    return path;
}

fmi2Component fmi2Instantiate(fmi2String instanceName, fmi2Type fmuType, fmi2String fmuGUID,
                              fmi2String fmuResourceLocation,
                              const fmi2CallbackFunctions *functions, fmi2Boolean visible,
                              fmi2Boolean loggingOn) {
    instance *I;
    int k;
    (void)visible;
    if (functions == NULL || functions->allocateMemory == NULL || functions->freeMemory == NULL) {
        if (functions != NULL && functions->logger != NULL)
            functions->logger(functions->componentEnvironment, instanceName, fmi2Error,
                              "logStatusError", "fmi2Instantiate: allocateMemory and "
                              "freeMemory must not be NULL");
        return NULL;
    }
#define REFUSE(...) \
    do { \
        if (functions->logger != NULL) \
            functions->logger(functions->componentEnvironment, instanceName, fmi2Error, \
                              "logStatusError", __VA_ARGS__); \
        return NULL; \
    } while (0)
    if (instanceName == NULL || instanceName[0] == '\0')
        REFUSE("fmi2Instantiate: instanceName must be a non-empty string");
    if (fmuType != fmi2CoSimulation)
        REFUSE("fmi2Instantiate: %s is a co-simulation FMU; fmuType must be fmi2CoSimulation",
               MR_MODEL_NAME);
    if (fmuGUID == NULL || strcmp(fmuGUID, MR_GUID) != 0)
        REFUSE("fmi2Instantiate: GUID %s does not match this binary's %s (a model description "
               "of another build of %s?)", fmuGUID == NULL ? "(null)" : fmuGUID, MR_GUID,
               MR_MODEL_NAME);
#undef REFUSE
    I = (instance *)functions->allocateMemory(1, sizeof(instance));
    if (I == NULL) return NULL;
    I->cb = *functions;
    I->m.glue = I;
    I->m.v = I->values;
    for (k = 0; k < N_LOG; k++) I->log_on[k] = 1;
    I->log_on[LOG_CALLS] = 0; /* see the top of the file */
    (void)loggingOn;
    I->name = (char *)functions->allocateMemory(strlen(instanceName) + 1, 1);
    I->m.state = functions->allocateMemory(1, mr_model_state_size > 0 ? mr_model_state_size : 1);
    if (I->name == NULL || I->m.state == NULL) {
        if (I->name != NULL) functions->freeMemory(I->name);
        if (I->m.state != NULL) functions->freeMemory(I->m.state);
        functions->freeMemory(I);
        return NULL;
    }
    strcpy(I->name, instanceName);
    I->resource_dir = resource_path(functions, fmuResourceLocation);
    start_values(I);
    if (mr_model_instantiate(&I->m, I->resource_dir) >= MR_ERROR) {
        log_status(I, fmi2Error, "fmi2Instantiate: %s could not be instantiated",
                   MR_MODEL_NAME);
        mr_model_free(&I->m);
        if (I->resource_dir != NULL) functions->freeMemory(I->resource_dir);
        functions->freeMemory(I->m.state);
        functions->freeMemory(I->name);
        functions->freeMemory(I);
        return NULL;
    }
    log_status(I, fmi2OK, "fmi2Instantiate(%s, GUID %s, resources %s)", instanceName, fmuGUID,
               I->resource_dir == NULL ? "(none)" : I->resource_dir);
    return I;
}

void fmi2FreeInstance(fmi2Component c) {
    instance *I = (instance *)c;
    fmi2CallbackFreeMemory release;
    if (I == NULL) return;
    log_status(I, fmi2OK, "fmi2FreeInstance");
    release = I->cb.freeMemory;
    mr_model_free(&I->m);
    if (I->resource_dir != NULL) release(I->resource_dir);
    release(I->m.state);
    release(I->name);
    release(I);
}

/* ------------------------------------------------------------------------------------- */
/* initialisation, termination, reset (2.1.6)                                             */
/* ------------------------------------------------------------------------------------- */

fmi2Status fmi2SetupExperiment(fmi2Component c, fmi2Boolean toleranceDefined,
                               fmi2Real tolerance, fmi2Real startTime,
                               fmi2Boolean stopTimeDefined, fmi2Real stopTime) {
    instance *I = checked(c, "fmi2SetupExperiment", ALLOWED_SetupExperiment);
    char a[32], b[32];
    (void)toleranceDefined;
    (void)tolerance;
    if (I == NULL) return fmi2Error;
    log_status(I, fmi2OK, "fmi2SetupExperiment(startTime=%s)", mr_repr(a, startTime));
    if (!isfinite(startTime) || (stopTimeDefined && !(stopTime >= startTime))) {
        log_status(I, fmi2Error, "fmi2SetupExperiment: startTime must be finite and stopTime "
                   ">= startTime but they were %s and %s", mr_repr(a, startTime),
                   stopTimeDefined ? mr_repr(b, stopTime) : "undefined");
        return fmi2Error;
    }
    I->m.start_time = startTime;
    I->m.time = startTime;
    return fmi2OK;
}

fmi2Status fmi2EnterInitializationMode(fmi2Component c) {
    instance *I = checked(c, "fmi2EnterInitializationMode", ALLOWED_EnterInitializationMode);
    if (I == NULL) return fmi2Error;
    log_status(I, fmi2OK, "fmi2EnterInitializationMode");
    I->m.phase = MR_INITIALISING;
    I->outputs_stale = 1;
    return fmi2OK;
}

fmi2Status fmi2ExitInitializationMode(fmi2Component c) {
    instance *I = checked(c, "fmi2ExitInitializationMode", ALLOWED_ExitInitializationMode);
    if (I == NULL) return fmi2Error;
    log_status(I, fmi2OK, "fmi2ExitInitializationMode");
    if (!parameters_in_bounds(I)) return fmi2Error;
    /* Parameters the model cannot use together (each inside its own range: i_passive above
     * i_max, say) are logged here with status fmi2Error, and the instance goes on to the
     * stepping state with the reason kept: every fmi2DoStep is then refused with fmi2Discard
     * and that reason, until fmi2Reset. That is the answer the Python twins can give
     * (pythonfmu 0.7.0 has no path from Python to an fmi2Error return: see
     * cosim/build/fmi_glue/slave.py), so both twins answer one value alike, at the same call. */
    if (mr_model_exit_initialization(&I->m) >= MR_ERROR) {
        strcpy(I->refusal, I->standing[0] != '\0'     ? I->standing
                           : I->last_error[0] != '\0' ? I->last_error
                                                      : "the model's initialisation failed");
    }
    I->standing[0] = '\0';
    I->m.phase = MR_STEPPING;
    I->m.time = I->m.start_time;
    I->outputs_stale = 1;
    I->last_error[0] = '\0';
    return fmi2OK;
}

fmi2Status fmi2Terminate(fmi2Component c) {
    instance *I = checked(c, "fmi2Terminate", ALLOWED_Terminate);
    if (I == NULL) return fmi2Error;
    log_status(I, fmi2OK, "fmi2Terminate");
    I->m.phase = MR_TERMINATED;
    return fmi2OK;
}

fmi2Status fmi2Reset(fmi2Component c) {
    instance *I = checked(c, "fmi2Reset", ALLOWED_Reset);
    if (I == NULL) return fmi2Error;
    log_status(I, fmi2OK, "fmi2Reset");
    start_values(I);
    return fmi2OK;
}

/* ------------------------------------------------------------------------------------- */
/* getting and setting values (2.1.7)                                                     */
/* ------------------------------------------------------------------------------------- */

#define GET_PREAMBLE(NAME, TYPE) \
    instance *I = checked(c, NAME, ALLOWED_Get); \
    size_t i; \
    if (I == NULL || !check_arrays(I, NAME, nvr, vr, value)) return fmi2Error; \
    for (i = 0; i < nvr; i++) \
        if (lookup(I, NAME, vr[i], TYPE) == NULL) return fmi2Error; \
    if (refresh_outputs(I, NAME) != fmi2OK) return fmi2Error

fmi2Status fmi2GetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       fmi2Real value[]) {
    GET_PREAMBLE("fmi2GetReal", MR_REAL);
    for (i = 0; i < nvr; i++) value[i] = I->values[vr[i]];
    return fmi2OK;
}

fmi2Status fmi2GetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Integer value[]) {
    GET_PREAMBLE("fmi2GetInteger", MR_INTEGER);
    for (i = 0; i < nvr; i++) value[i] = (fmi2Integer)I->values[vr[i]];
    return fmi2OK;
}

fmi2Status fmi2GetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          fmi2Boolean value[]) {
    GET_PREAMBLE("fmi2GetBoolean", MR_BOOLEAN);
    for (i = 0; i < nvr; i++) value[i] = I->values[vr[i]] != 0.0 ? fmi2True : fmi2False;
    return fmi2OK;
}

fmi2Status fmi2GetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         fmi2String value[]) {
    instance *I = checked(c, "fmi2GetString", ALLOWED_Get);
    if (I == NULL || !check_arrays(I, "fmi2GetString", nvr, vr, value)) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    log_status(I, fmi2Error, "fmi2GetString: %s has no String variables (value reference %u)",
               MR_MODEL_NAME, (unsigned)vr[0]);
    return fmi2Error;
}

/* every value is checked before any is stored: a refused call changes nothing */
#define SET_BODY(NAME, TYPE, CONVERT) \
    instance *I = checked(c, NAME, ALLOWED_Set); \
    size_t i; \
    if (I == NULL || !check_arrays(I, NAME, nvr, vr, value)) return fmi2Error; \
    for (i = 0; i < nvr; i++) { \
        const mr_variable *var = lookup(I, NAME, vr[i], TYPE); \
        if (var == NULL || !settable(I, NAME, var) || !in_range(I, NAME, var, CONVERT)) \
            return fmi2Error; \
    } \
    for (i = 0; i < nvr; i++) store(I, vr[i], CONVERT); \
    return fmi2OK

fmi2Status fmi2SetReal(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                       const fmi2Real value[]) {
    SET_BODY("fmi2SetReal", MR_REAL, value[i]);
}

fmi2Status fmi2SetInteger(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Integer value[]) {
    SET_BODY("fmi2SetInteger", MR_INTEGER, (double)value[i]);
}

fmi2Status fmi2SetBoolean(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                          const fmi2Boolean value[]) {
    SET_BODY("fmi2SetBoolean", MR_BOOLEAN, (value[i] ? 1.0 : 0.0));
}

fmi2Status fmi2SetString(fmi2Component c, const fmi2ValueReference vr[], size_t nvr,
                         const fmi2String value[]) {
    instance *I = checked(c, "fmi2SetString", ALLOWED_Set);
    if (I == NULL || !check_arrays(I, "fmi2SetString", nvr, vr, value)) return fmi2Error;
    if (nvr == 0) return fmi2OK;
    log_status(I, fmi2Error, "fmi2SetString: %s has no String variables (value reference %u)",
               MR_MODEL_NAME, (unsigned)vr[0]);
    return fmi2Error;
}

/* ------------------------------------------------------------------------------------- */
/* FMU state (2.1.8)                                                                      */
/* ------------------------------------------------------------------------------------- */

static void fill_header(state_header *h) {
    memset(h, 0, sizeof *h);
    h->magic = STATE_MAGIC;
    h->n_variables = MR_N_VARIABLES;
    h->model_state_size = (unsigned long)mr_model_state_size;
    strncpy(h->guid, MR_GUID, sizeof h->guid - 1);
}

static int header_matches(instance *I, const char *function, const state_header *h) {
    state_header ours;
    fill_header(&ours);
    if (memcmp(h, &ours, sizeof ours) != 0) {
        log_status(I, fmi2Error, "%s: the FMU state was not made by this FMU (%s, GUID %s)",
                   function, MR_MODEL_NAME, MR_GUID);
        return 0;
    }
    return 1;
}

static void save(instance *I, fmu_state *s) {
    fill_header(&s->header);
    s->scalars.start_time = I->m.start_time;
    s->scalars.time = I->m.time;
    s->scalars.phase = (int)I->m.phase;
    s->scalars.parameters_changed = I->m.parameters_changed;
    s->scalars.outputs_stale = I->outputs_stale;
    memcpy(s->scalars.refusal, I->refusal, sizeof I->refusal);
    memcpy(s->values, I->values, sizeof I->values);
    memcpy((char *)s + sizeof(fmu_state), I->m.state, mr_model_state_size);
}

static void restore(instance *I, const fmu_state *s) {
    I->m.start_time = s->scalars.start_time;
    I->m.time = s->scalars.time;
    I->m.phase = (mr_phase)s->scalars.phase;
    I->m.parameters_changed = s->scalars.parameters_changed;
    I->outputs_stale = s->scalars.outputs_stale;
    memcpy(I->refusal, s->scalars.refusal, sizeof I->refusal);
    I->refusal[sizeof I->refusal - 1] = '\0'; /* a deserialized state is not trusted */
    memcpy(I->values, s->values, sizeof I->values);
    memcpy(I->m.state, (const char *)s + sizeof(fmu_state), mr_model_state_size);
}

fmi2Status fmi2GetFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    instance *I = checked(c, "fmi2GetFMUstate", ALLOWED_FMUstate);
    fmu_state *s;
    if (I == NULL) return fmi2Error;
    if (FMUstate == NULL) {
        log_status(I, fmi2Error, "fmi2GetFMUstate: FMUstate must not be NULL");
        return fmi2Error;
    }
    s = (fmu_state *)*FMUstate;
    if (s == NULL) {
        s = (fmu_state *)I->cb.allocateMemory(1, fmu_state_size());
        if (s == NULL) {
            log_status(I, fmi2Error, "fmi2GetFMUstate: out of memory");
            return fmi2Error;
        }
    } else if (!header_matches(I, "fmi2GetFMUstate", &s->header)) {
        return fmi2Error;
    }
    save(I, s);
    *FMUstate = s;
    return fmi2OK;
}

fmi2Status fmi2SetFMUstate(fmi2Component c, fmi2FMUstate FMUstate) {
    instance *I = checked(c, "fmi2SetFMUstate", ALLOWED_FMUstate);
    if (I == NULL) return fmi2Error;
    if (FMUstate == NULL) {
        log_status(I, fmi2Error, "fmi2SetFMUstate: FMUstate must not be NULL");
        return fmi2Error;
    }
    if (!header_matches(I, "fmi2SetFMUstate", &((const fmu_state *)FMUstate)->header))
        return fmi2Error;
    restore(I, (const fmu_state *)FMUstate);
    return fmi2OK;
}

fmi2Status fmi2FreeFMUstate(fmi2Component c, fmi2FMUstate *FMUstate) {
    instance *I = checked(c, "fmi2FreeFMUstate", ALLOWED_FMUstate);
    if (I == NULL) return fmi2Error;
    if (FMUstate == NULL || *FMUstate == NULL) return fmi2OK;
    if (!header_matches(I, "fmi2FreeFMUstate", &((const fmu_state *)*FMUstate)->header))
        return fmi2Error;
    I->cb.freeMemory(*FMUstate);
    *FMUstate = NULL;
    return fmi2OK;
}

fmi2Status fmi2SerializedFMUstateSize(fmi2Component c, fmi2FMUstate FMUstate, size_t *size) {
    instance *I = checked(c, "fmi2SerializedFMUstateSize", ALLOWED_FMUstate);
    if (I == NULL) return fmi2Error;
    if (FMUstate == NULL || size == NULL) {
        log_status(I, fmi2Error, "fmi2SerializedFMUstateSize: FMUstate and size must not be "
                   "NULL");
        return fmi2Error;
    }
    *size = fmu_state_size();
    return fmi2OK;
}

fmi2Status fmi2SerializeFMUstate(fmi2Component c, fmi2FMUstate FMUstate,
                                 fmi2Byte serializedState[], size_t size) {
    instance *I = checked(c, "fmi2SerializeFMUstate", ALLOWED_FMUstate);
    if (I == NULL) return fmi2Error;
    if (FMUstate == NULL || serializedState == NULL) {
        log_status(I, fmi2Error, "fmi2SerializeFMUstate: FMUstate and serializedState must "
                   "not be NULL");
        return fmi2Error;
    }
    if (size < fmu_state_size()) {
        log_status(I, fmi2Error, "fmi2SerializeFMUstate: the buffer holds %lu bytes; the state "
                   "needs %lu", (unsigned long)size, (unsigned long)fmu_state_size());
        return fmi2Error;
    }
    if (!header_matches(I, "fmi2SerializeFMUstate", &((const fmu_state *)FMUstate)->header))
        return fmi2Error;
    memcpy(serializedState, FMUstate, fmu_state_size());
    return fmi2OK;
}

fmi2Status fmi2DeSerializeFMUstate(fmi2Component c, const fmi2Byte serializedState[],
                                   size_t size, fmi2FMUstate *FMUstate) {
    instance *I = checked(c, "fmi2DeSerializeFMUstate", ALLOWED_FMUstate);
    state_header h;
    if (I == NULL) return fmi2Error;
    if (serializedState == NULL || FMUstate == NULL) {
        log_status(I, fmi2Error, "fmi2DeSerializeFMUstate: serializedState and FMUstate must "
                   "not be NULL");
        return fmi2Error;
    }
    if (size != fmu_state_size()) {
        log_status(I, fmi2Error, "fmi2DeSerializeFMUstate: a state of %s has %lu bytes but "
                   "%lu were given", MR_MODEL_NAME, (unsigned long)fmu_state_size(),
                   (unsigned long)size);
        return fmi2Error;
    }
    memcpy(&h, serializedState, sizeof h);
    if (!header_matches(I, "fmi2DeSerializeFMUstate", &h)) return fmi2Error;
    if (*FMUstate == NULL) {
        *FMUstate = I->cb.allocateMemory(1, fmu_state_size());
        if (*FMUstate == NULL) {
            log_status(I, fmi2Error, "fmi2DeSerializeFMUstate: out of memory");
            return fmi2Error;
        }
    } else if (!header_matches(I, "fmi2DeSerializeFMUstate",
                               &((const fmu_state *)*FMUstate)->header)) {
        return fmi2Error;
    }
    memcpy(*FMUstate, serializedState, size);
    return fmi2OK;
}

fmi2Status fmi2GetDirectionalDerivative(fmi2Component c, const fmi2ValueReference vUnknown_ref[],
                                        size_t nUnknown, const fmi2ValueReference vKnown_ref[],
                                        size_t nKnown, const fmi2Real dvKnown[],
                                        fmi2Real dvUnknown[]) {
    instance *I = (instance *)c;
    (void)vUnknown_ref; (void)nUnknown; (void)vKnown_ref; (void)nKnown; (void)dvKnown;
    (void)dvUnknown;
    log_status(I, fmi2Error, "fmi2GetDirectionalDerivative: not provided by %s "
               "(providesDirectionalDerivative is false)", MR_MODEL_NAME);
    return fmi2Error;
}

/* ------------------------------------------------------------------------------------- */
/* co-simulation (4.2)                                                                    */
/* ------------------------------------------------------------------------------------- */

fmi2Status fmi2SetRealInputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                       size_t nvr, const fmi2Integer order[],
                                       const fmi2Real value[]) {
    instance *I = (instance *)c;
    (void)vr; (void)order; (void)value;
    if (nvr == 0) return fmi2OK;
    log_status(I, fmi2Error, "fmi2SetRealInputDerivatives: %s does not interpolate inputs "
               "(canInterpolateInputs is false)", MR_MODEL_NAME);
    return fmi2Error;
}

fmi2Status fmi2GetRealOutputDerivatives(fmi2Component c, const fmi2ValueReference vr[],
                                        size_t nvr, const fmi2Integer order[],
                                        fmi2Real value[]) {
    instance *I = (instance *)c;
    (void)vr; (void)order; (void)value;
    if (nvr == 0) return fmi2OK;
    log_status(I, fmi2Error, "fmi2GetRealOutputDerivatives: %s provides no output derivatives "
               "(maxOutputDerivativeOrder is 0)", MR_MODEL_NAME);
    return fmi2Error;
}

/* A step that cannot be taken (outside the stepping state, a step size that is not > 0 and
 * finite) is refused with fmi2Discard: the state stays at currentCommunicationPoint
 * (fmi2GetRealStatus(fmi2LastSuccessfulTime) says so), the reason is logged with status
 * fmi2Error. fmi2Discard is a status FMI 2.0.4 (2.1.3) lists for fmi2DoStep; it is the one
 * refusal the Python twins can give too (pythonfmu 0.7.0's fmi2DoStep returns fmi2OK, for
 * do_step returning True, fmi2Discard, for False, or fmi2Fatal, for an exception), so one
 * wrong call gets one answer from both twins. */
fmi2Status fmi2DoStep(fmi2Component c, fmi2Real currentCommunicationPoint,
                      fmi2Real communicationStepSize, fmi2Boolean noSetFMUStatePriorToCurrentPoint) {
    instance *I = (instance *)c;
    char t[32], h[32];
    mr_status s;
    (void)noSetFMUStatePriorToCurrentPoint;
    if (I == NULL) return fmi2Error;
    if (I->m.phase != MR_STEPPING) {
        log_status(I, fmi2Error, "fmi2DoStep at t=%s s refused: the instance is %s; doStep is "
                   "allowed only after fmi2ExitInitializationMode and before fmi2Terminate",
                   mr_repr(t, currentCommunicationPoint), phase_name(I->m.phase));
        return fmi2Discard;
    }
    if (I->log_on[LOG_CALLS])
        log_status(I, fmi2OK, "fmi2DoStep(currentCommunicationPoint=%s, "
                   "communicationStepSize=%s)", mr_repr(t, currentCommunicationPoint),
                   mr_repr(h, communicationStepSize));
    if (!(communicationStepSize > 0.0 && isfinite(communicationStepSize))) {
        log_status(I, fmi2Error, "fmi2DoStep: communication step size must be > 0 s and finite "
                   "but was %s (at t=%s s)", mr_repr(h, communicationStepSize),
                   mr_repr(t, currentCommunicationPoint));
        return fmi2Discard;
    }
    if (!isfinite(currentCommunicationPoint)) {
        log_status(I, fmi2Error, "fmi2DoStep: currentCommunicationPoint must be finite but "
                   "was %s", mr_repr(t, currentCommunicationPoint));
        return fmi2Discard;
    }
    if (I->refusal[0] != '\0') {
        log_status(I, fmi2Error, "fmi2DoStep at t=%s s refused: %s",
                   mr_repr(t, currentCommunicationPoint), I->refusal);
        return fmi2Discard;
    }
    I->m.time = currentCommunicationPoint;
    s = mr_model_do_step(&I->m, currentCommunicationPoint, communicationStepSize);
    if (s >= MR_DISCARD) return to_fmi2(s);
    I->m.time = currentCommunicationPoint + communicationStepSize;
    I->outputs_stale = 1;
    I->last_error[0] = '\0';
    return to_fmi2(s);
}

fmi2Status fmi2CancelStep(fmi2Component c) {
    instance *I = (instance *)c;
    log_status(I, fmi2Error, "fmi2CancelStep: %s never returns fmi2Pending, so there is no "
               "step to cancel", MR_MODEL_NAME);
    return fmi2Error;
}

fmi2Status fmi2GetStatus(fmi2Component c, const fmi2StatusKind s, fmi2Status *value) {
    instance *I = (instance *)c;
    (void)value;
    log_status(I, fmi2Discard, "fmi2GetStatus(%d): no status of this kind (%s steps "
               "synchronously)", (int)s, MR_MODEL_NAME);
    return fmi2Discard;
}

fmi2Status fmi2GetRealStatus(fmi2Component c, const fmi2StatusKind s, fmi2Real *value) {
    instance *I = (instance *)c;
    if (I == NULL) return fmi2Error;
    if (s == fmi2LastSuccessfulTime && value != NULL) {
        *value = I->m.time;
        return fmi2OK;
    }
    log_status(I, fmi2Discard, "fmi2GetRealStatus(%d): only fmi2LastSuccessfulTime is "
               "available", (int)s);
    return fmi2Discard;
}

fmi2Status fmi2GetIntegerStatus(fmi2Component c, const fmi2StatusKind s, fmi2Integer *value) {
    instance *I = (instance *)c;
    (void)value;
    log_status(I, fmi2Discard, "fmi2GetIntegerStatus(%d): no status of this kind", (int)s);
    return fmi2Discard;
}

fmi2Status fmi2GetBooleanStatus(fmi2Component c, const fmi2StatusKind s, fmi2Boolean *value) {
    instance *I = (instance *)c;
    if (I == NULL) return fmi2Error;
    if (s == fmi2Terminated && value != NULL) {
        *value = fmi2False; /* a discarded step can be retried with a shorter one */
        return fmi2OK;
    }
    log_status(I, fmi2Discard, "fmi2GetBooleanStatus(%d): only fmi2Terminated is available",
               (int)s);
    return fmi2Discard;
}

fmi2Status fmi2GetStringStatus(fmi2Component c, const fmi2StatusKind s, fmi2String *value) {
    instance *I = (instance *)c;
    (void)value;
    log_status(I, fmi2Discard, "fmi2GetStringStatus(%d): no status of this kind", (int)s);
    return fmi2Discard;
}
