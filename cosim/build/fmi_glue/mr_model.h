/* mr_model.h: the interface between the shared FMI 2.0 glue (fmi2_glue.c) and one model.
 *
 * The glue implements every fmi2* function once, for all four native FMUs of
 * mr-suspension-cosim: the calling-sequence state machine, value storage and checks,
 * logging, FMU states and their serialization. A model (vehicle_plant.c, mr_damper.c, ...)
 * holds the physics and no FMI symbol: it implements the mr_model_* functions below and
 * reads and writes the variables in m->v, indexed by value reference (VR_<name>, from the
 * generated mr_variables.h).
 *
 * Storage. m->v holds one double per variable, whatever its FMI type: an Integer or a
 * Boolean is stored as the exact double of its value (Booleans as 0.0 or 1.0). m->state is
 * the model's own state, mr_model_state_size bytes of plain data (no pointers): the glue
 * copies it byte for byte for fmi2GetFMUstate and serializes it as it is. m->data is
 * read-only data the model loads at instantiation (the road table); it is not part of the
 * FMU state.
 *
 * No allocation in fmi2DoStep: mr_model_do_step and mr_model_outputs must not allocate.
 *
 * C99, no dependency beyond the C standard library and libm.
 */
#ifndef MR_MODEL_H
#define MR_MODEL_H

#include <stddef.h>

/* Linked with other source-code FMUs (FMI 2.0.4, 2.3: every fmi2 function is prefixed with
 * FMI2_FUNCTION_PREFIX, for example MRDamper_), the functions and data below are prefixed
 * too, so that two models linked into one program do not collide: every external symbol
 * of a model compiled with the prefix starts with it. */
#if defined(FMI2_FUNCTION_PREFIX)
#define MR_PASTE_(a, b) a##b
#define MR_PASTE(a, b) MR_PASTE_(a, b)
#define MR_PREFIXED(name) MR_PASTE(FMI2_FUNCTION_PREFIX, name)
#define mr_model_state_size MR_PREFIXED(mr_model_state_size)
#define mr_model_instantiate MR_PREFIXED(mr_model_instantiate)
#define mr_model_free MR_PREFIXED(mr_model_free)
#define mr_model_reset MR_PREFIXED(mr_model_reset)
#define mr_model_exit_initialization MR_PREFIXED(mr_model_exit_initialization)
#define mr_model_do_step MR_PREFIXED(mr_model_do_step)
#define mr_model_outputs MR_PREFIXED(mr_model_outputs)
#define mr_log MR_PREFIXED(mr_log)
#define mr_repr MR_PREFIXED(mr_repr)
#define mr_alloc MR_PREFIXED(mr_alloc)
#define mr_free MR_PREFIXED(mr_free)
#endif

typedef enum { MR_OK = 0, MR_WARNING = 1, MR_DISCARD = 2, MR_ERROR = 3 } mr_status;
typedef enum { MR_REAL = 0, MR_INTEGER = 1, MR_BOOLEAN = 2 } mr_type;
typedef enum { MR_PARAMETER = 0, MR_INPUT = 1, MR_OUTPUT = 2, MR_LOCAL = 3 } mr_causality;

/* The phases of the FMI 2.0 co-simulation state machine that a model may need to know. */
typedef enum {
    MR_INSTANTIATED = 0,  /* after fmi2Instantiate or fmi2Reset, before initialisation */
    MR_INITIALISING = 1,  /* between fmi2EnterInitializationMode and fmi2ExitInitializationMode */
    MR_STEPPING = 2,      /* after fmi2ExitInitializationMode */
    MR_TERMINATED = 3     /* after fmi2Terminate */
} mr_phase;

/* One variable of the FMU, as its modelDescription.xml declares it (generated). */
typedef struct {
    const char *name;
    mr_type type;
    mr_causality causality;
    double start;    /* start value of parameters and inputs (0 for outputs) */
    int has_min;     /* declared min: fmi2Set* of a value below it is refused */
    double min;
    int has_max;     /* declared max */
    double max;
    /* the physics' own bound, checked for parameters at fmi2ExitInitializationMode with
     * the same message as the Python twin: "<name> must be > lo unit and <= hi unit but
     * was <value>" (">=" when lo_strict is 0) */
    int checked;
    double lo;
    int lo_strict;
    double hi;
    const char *unit;
} mr_variable;

typedef struct mr_instance mr_instance;

struct mr_instance {
    /* --- for the model ------------------------------------------------------------- */
    double *v;            /* the variables' values, indexed by value reference */
    void *state;          /* mr_model_state_size bytes of the model's state */
    const void *data;     /* read-only data from mr_model_instantiate, or NULL */
    double start_time;    /* from fmi2SetupExperiment (0 until then) */
    double time;          /* the current communication point */
    mr_phase phase;
    int parameters_changed; /* set by the glue whenever a parameter is set; the model clears it */

    /* --- the glue's own (models do not touch these) -------------------------------- */
    void *glue;
};

/* --- implemented by the model ------------------------------------------------------- */

/* Size of the model's state (m->state), allocated and zeroed by the glue. */
extern const size_t mr_model_state_size;

/* Called once by fmi2Instantiate after m->v holds the start values and mr_model_reset has
 * run (on a zeroed state; m->data is still NULL then). resource_dir is the
 * FMU's resources folder as a file-system path (NULL if the host gave none). Load any
 * read-only data into m->data with mr_alloc. */
mr_status mr_model_instantiate(mr_instance *m, const char *resource_dir);

/* Free what mr_model_instantiate allocated (fmi2FreeInstance). */
void mr_model_free(mr_instance *m);

/* Put m->state to its initial value; m->v already holds the start values (after
 * fmi2Instantiate and after fmi2Reset). */
void mr_model_reset(mr_instance *m);

/* fmi2ExitInitializationMode: check what the glue does not (it has checked each parameter
 * against its declared min/max when it was set, and against the generated physics bounds
 * just before this call), derive what depends on the parameters, and set the initial
 * state. Return MR_ERROR, with the reason logged, if the parameters are not valid: the
 * glue then goes on to the stepping state with fmi2OK and refuses every fmi2DoStep with
 * fmi2Discard and that reason until fmi2Reset, the one answer the Python twins can give. */
mr_status mr_model_exit_initialization(mr_instance *m);

/* fmi2DoStep from m->time = t over h (> 0 and finite: the glue checks). Returns MR_OK, or
 * MR_DISCARD / MR_ERROR with the reason logged (the state then stays as it was). */
mr_status mr_model_do_step(mr_instance *m, double t, double h);

/* Write the outputs (and locals) into m->v from the state and the inputs as they stand.
 * The glue calls it before outputs are read whenever an input or a parameter was set or a
 * step was taken since the last call. In MR_INITIALISING it may be called several times.
 * MR_ERROR (with the reason logged) fails the fmi2Get* call that needed the outputs, but
 * in MR_INITIALISING, where the call returns fmi2OK with the outputs as they stand (the
 * Python twins' answer; fmi2ExitInitializationMode decides). They are computed again at
 * the next call. */
mr_status mr_model_outputs(mr_instance *m);

/* --- provided by the glue ---------------------------------------------------------- */

/* Log a message with the given status, in category logStatusWarning, logStatusDiscard,
 * logStatusError, or logCalls for MR_OK; printf format. An error message is logged once
 * while it stands: the same text again, with no successful set or step in between, is
 * dropped. */
void mr_log(mr_instance *m, mr_status status, const char *format, ...)
#if defined(__GNUC__)
    __attribute__((format(printf, 3, 4)))
#endif
    ;

/* x as Python's repr(float) writes it: the shortest text that reads back as x, with ".0"
 * on an integral value ("1800.0", "0.001", "1e-05", "nan", "inf"). buf must hold
 * MR_REPR_SIZE chars. */
#define MR_REPR_SIZE 32
const char *mr_repr(char *buf, double x);

/* Memory from the host's allocateMemory callback (zeroed), and back. */
void *mr_alloc(mr_instance *m, size_t size);
void mr_free(mr_instance *m, void *p);

#endif /* MR_MODEL_H */
