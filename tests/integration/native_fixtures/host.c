/* host.c: a minimal FMI 2.0 co-simulation host in C, for the tests of the native FMUs.
 *
 * No Python in the process. It binds the FMI functions of each FMU through the FMI 2.0
 * headers' types, in one of three ways chosen when it is compiled:
 *   - on Linux, dlopen of binaries/linux64/<id>.so;
 *   - on Windows (mingw-w64; run under Wine by the tests), LoadLibrary of the .dll;
 *   - with -DHOST_STATIC -DHOST_MODELS="X(Id1) X(Id2) ...", the source-code FMUs linked
 *     into the program, each compiled with -DFMI2_FUNCTION_PREFIX=<Id>_ (FMI 2.0.4, 2.3).
 *
 * Two modes. Any status other than fmi2OK ends it with exit code 1 and a message naming
 * the call.
 *
 *   host UNZIPPED_FMU MODEL_IDENTIFIER GUID N_STEPS OUTPUT_VR [OUTPUT_VR ...]
 *     (dlopen only) the standard calling sequence on two instances: instantiate, setup,
 *     initialise, step, get/set and serialize the FMU state, reset, terminate, free;
 *     prints "t value value ..." for the outputs after the last step.
 *
 *   host --plan PLAN OUT
 *     runs a system of FMUs (the car) as PLAN says, one record a line, fields separated
 *     by tabs (a double is given as the 16 hex digits of its bits, so that no decimal
 *     conversion of the C library enters):
 *       fmu <id> <binary path> <resource URI> <GUID>
 *       instance <fmu index> <name>
 *       start <instance> R|I|B <value reference> <value: bits for R, decimal for I, B>
 *       connect <from instance> <from vr> <to instance> <to vr>     (Real variables)
 *       record <instance> <vr>                                      (Real variables)
 *       run <n steps> <step size bits>
 *     Every instance is set up at t = 0 and given its start values; in initialization mode
 *     the connections are gone through in order (instances + 1 times); after
 *     fmi2ExitInitializationMode every source is read. Then, Jacobi: each step sets every
 *     connection's input from the values read after the last step, steps every instance
 *     from the same time t_k = k h, and reads the sources and the recorded variables.
 *     OUT gets the recorded values after each step, n steps x records doubles, in the
 *     machine's byte order.
 */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

#if !defined(HOST_STATIC)
#if defined(_WIN32)
#include <windows.h>
#else
#include <dlfcn.h>
#endif
#endif

/* the functions a host needs, as fmi2<Name> */
#define HOST_FUNCTIONS(F, M) \
    F(M, GetVersion) F(M, Instantiate) F(M, SetupExperiment) F(M, EnterInitializationMode) \
    F(M, ExitInitializationMode) F(M, SetReal) F(M, SetInteger) F(M, SetBoolean) \
    F(M, GetReal) F(M, DoStep) F(M, GetFMUstate) F(M, SetFMUstate) F(M, FreeFMUstate) \
    F(M, SerializedFMUstateSize) F(M, SerializeFMUstate) F(M, DeSerializeFMUstate) \
    F(M, Reset) F(M, Terminate) F(M, FreeInstance)

#define API_FIELD(M, N) fmi2##N##TYPE *N;
typedef struct {
    HOST_FUNCTIONS(API_FIELD, unused)
    void *library;
} fmu_api;

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    va_list ap;
    (void)env;
    fprintf(stderr, "[%d] %s %s: ", (int)status, name, category);
    va_start(ap, message);
    vfprintf(stderr, message, ap);
    va_end(ap);
    fprintf(stderr, "\n");
}

/* ------------------------------------------------------------------------------------- */
/* binding the functions                                                                  */
/* ------------------------------------------------------------------------------------- */

#if defined(HOST_STATIC)
#define DECLARE_FN(M, N) extern fmi2##N##TYPE M##_fmi2##N;
#define X(M) HOST_FUNCTIONS(DECLARE_FN, M)
HOST_MODELS
#undef X

#define BIND_FN(M, N) api->N = M##_fmi2##N;
static int bind_fmu(fmu_api *api, const char *id, const char *binary) {
    (void)binary;
    api->library = NULL;
#define X(M) \
    if (strcmp(id, #M) == 0) { \
        HOST_FUNCTIONS(BIND_FN, M) \
        return 0; \
    }
    HOST_MODELS
#undef X
    fprintf(stderr, "%s is not linked into this host\n", id);
    return 1;
}
#else
/* the address of a function of the library (memcpy: ISO C has no conversion between object
 * and function pointers) */
static int symbol(void *library, const char *name, void *function, size_t size) {
#if defined(_WIN32)
    FARPROC p = GetProcAddress((HMODULE)library, name);
#else
    void *p = dlsym(library, name);
#endif
    if (p == NULL || size != sizeof p) {
        fprintf(stderr, "missing symbol %s\n", name);
        return 1;
    }
    memcpy(function, &p, sizeof p);
    return 0;
}

#define LOAD_FN(M, N) if (symbol(api->library, "fmi2" #N, &api->N, sizeof api->N)) return 1;
static int bind_fmu(fmu_api *api, const char *id, const char *binary) {
    (void)id;
#if defined(_WIN32)
    api->library = (void *)LoadLibraryA(binary);
    if (api->library == NULL) {
        fprintf(stderr, "LoadLibrary %s: error %lu\n", binary, (unsigned long)GetLastError());
        return 1;
    }
#else
    api->library = dlopen(binary, RTLD_NOW | RTLD_LOCAL);
    if (api->library == NULL) {
        fprintf(stderr, "dlopen: %s\n", dlerror());
        return 1;
    }
#endif
    HOST_FUNCTIONS(LOAD_FN, unused)
    return 0;
}
#endif

#define CHECK(CALL) \
    do { \
        fmi2Status s_ = (CALL); \
        if (s_ != fmi2OK) { fprintf(stderr, "%s returned %d\n", #CALL, (int)s_); return 1; } \
    } while (0)

/* ------------------------------------------------------------------------------------- */
/* one FMU: the calling sequence on two instances                                         */
/* ------------------------------------------------------------------------------------- */

static int single(int argc, char **argv) {
    char path[4096], uri[4200];
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmu_api f;
    fmi2Component a, b;
    fmi2FMUstate state = NULL, copy = NULL;
    fmi2ValueReference vr[64];
    fmi2Real ya[64], yb[64];
    size_t n_out, size, i;
    fmi2Byte *bytes;
    int k, n_steps;
    const double h = 1e-3;
    if (argc < 6) {
        fprintf(stderr, "usage: host UNZIPPED_FMU MODEL_IDENTIFIER GUID N_STEPS VR...\n"
                        "       host --plan PLAN OUT\n");
        return 2;
    }
    n_steps = atoi(argv[4]);
    n_out = (size_t)(argc - 5);
    if (n_out > 64) return 2;
    for (i = 0; i < n_out; i++) vr[i] = (fmi2ValueReference)atoi(argv[5 + i]);
    snprintf(path, sizeof path, "%s/binaries/linux64/%s.so", argv[1], argv[2]);
    snprintf(uri, sizeof uri, "file://%s/resources", argv[1]);
    if (bind_fmu(&f, argv[2], path)) return 1;
    if (strcmp(f.GetVersion(), "2.0") != 0) { fprintf(stderr, "not FMI 2.0\n"); return 1; }
    a = f.Instantiate("a", fmi2CoSimulation, argv[3], uri, &cb, fmi2False, fmi2True);
    b = f.Instantiate("b", fmi2CoSimulation, argv[3], uri, &cb, fmi2False, fmi2True);
    if (a == NULL || b == NULL) { fprintf(stderr, "fmi2Instantiate failed\n"); return 1; }
    for (k = 0; k < 2; k++) {
        fmi2Component c = k == 0 ? a : b;
        CHECK(f.SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0));
        CHECK(f.EnterInitializationMode(c));
        CHECK(f.ExitInitializationMode(c));
    }
    /* a steps half way, saves its state, steps on; b gets the state serialized */
    for (k = 0; k < n_steps / 2; k++) CHECK(f.DoStep(a, k * h, h, fmi2True));
    CHECK(f.GetFMUstate(a, &state));
    CHECK(f.SerializedFMUstateSize(a, state, &size));
    bytes = (fmi2Byte *)malloc(size);
    CHECK(f.SerializeFMUstate(a, state, bytes, size));
    CHECK(f.DeSerializeFMUstate(b, bytes, size, &copy));
    CHECK(f.SetFMUstate(b, copy));
    free(bytes);
    for (k = n_steps / 2; k < n_steps; k++) {
        CHECK(f.DoStep(a, k * h, h, fmi2True));
        CHECK(f.DoStep(b, k * h, h, fmi2True));
    }
    CHECK(f.GetReal(a, vr, n_out, ya));
    CHECK(f.GetReal(b, vr, n_out, yb));
    if (memcmp(ya, yb, n_out * sizeof(fmi2Real)) != 0) {
        fprintf(stderr, "the restored instance differs\n");
        return 1;
    }
    CHECK(f.FreeFMUstate(a, &state));
    CHECK(f.FreeFMUstate(b, &copy));
    CHECK(f.Reset(b));
    CHECK(f.Terminate(a));
    f.FreeInstance(a);
    f.FreeInstance(b);
    printf("%.17g", n_steps * h);
    for (i = 0; i < n_out; i++) printf(" %.17g", ya[i]);
    printf("\n");
#if !defined(HOST_STATIC) && !defined(_WIN32)
    dlclose(f.library);
#endif
    return 0;
}

/* ------------------------------------------------------------------------------------- */
/* a system of FMUs (--plan)                                                              */
/* ------------------------------------------------------------------------------------- */

#define MAX_FMUS 16
#define MAX_INSTANCES 32
#define MAX_STARTS 512
#define MAX_LINKS 256
#define FIELD_SIZE 4200

typedef struct { int inst; fmi2ValueReference vr; } port;
typedef struct { int inst; char type; fmi2ValueReference vr; double real; int integer; } start;
typedef struct { port from, to; } connection;

static char fmu_id[MAX_FMUS][256], fmu_binary[MAX_FMUS][FIELD_SIZE];
static char fmu_uri[MAX_FMUS][FIELD_SIZE], fmu_guid[MAX_FMUS][64];
static fmu_api apis[MAX_FMUS];
static int inst_fmu[MAX_INSTANCES];
static char inst_name[MAX_INSTANCES][64];
static fmi2Component comps[MAX_INSTANCES];
static start starts[MAX_STARTS];
static connection links[MAX_LINKS];
static port records[MAX_LINKS];
static double link_values[MAX_LINKS];

static double from_bits(const char *hex) {
    unsigned long long bits = 0;
    double x;
    for (; *hex != '\0'; hex++) {
        int d = *hex >= '0' && *hex <= '9' ? *hex - '0'
              : *hex >= 'a' && *hex <= 'f' ? *hex - 'a' + 10 : -1;
        if (d < 0) break;
        bits = bits << 4 | (unsigned long long)d;
    }
    memcpy(&x, &bits, sizeof x);
    return x;
}

/* the tab-separated fields of line, at most n; their number */
static int fields(char *line, char **out, int n) {
    int k = 0;
    char *p = line;
    line[strcspn(line, "\r\n")] = '\0';
    while (k < n) {
        out[k++] = p;
        p = strchr(p, '\t');
        if (p == NULL) break;
        *p++ = '\0';
    }
    return k;
}

static int get(int i, fmi2ValueReference vr, double *value) {
    fmi2Status s = apis[inst_fmu[i]].GetReal(comps[i], &vr, 1, value);
    if (s != fmi2OK) fprintf(stderr, "fmi2GetReal(%s, %u) returned %d\n", inst_name[i],
                             (unsigned)vr, (int)s);
    return s != fmi2OK;
}

static int set(int i, fmi2ValueReference vr, double value) {
    fmi2Status s = apis[inst_fmu[i]].SetReal(comps[i], &vr, 1, &value);
    if (s != fmi2OK) fprintf(stderr, "fmi2SetReal(%s, %u) returned %d\n", inst_name[i],
                             (unsigned)vr, (int)s);
    return s != fmi2OK;
}

static int plan(const char *plan_path, const char *out_path) {
    static char line[3 * FIELD_SIZE];
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    int n_fmus = 0, n_inst = 0, n_starts = 0, n_links = 0, n_records = 0, i, k, pass;
    long n_steps = -1, step;
    double h = 0.0, *row;
    FILE *in = fopen(plan_path, "r"), *out;
    if (in == NULL) { fprintf(stderr, "cannot read %s\n", plan_path); return 2; }
    while (fgets(line, sizeof line, in) != NULL) {
        char *f[6];
        int n = fields(line, f, 6);
        if (n == 5 && strcmp(f[0], "fmu") == 0 && n_fmus < MAX_FMUS) {
            snprintf(fmu_id[n_fmus], sizeof fmu_id[0], "%s", f[1]);
            snprintf(fmu_binary[n_fmus], sizeof fmu_binary[0], "%s", f[2]);
            snprintf(fmu_uri[n_fmus], sizeof fmu_uri[0], "%s", f[3]);
            snprintf(fmu_guid[n_fmus], sizeof fmu_guid[0], "%s", f[4]);
            n_fmus++;
        } else if (n == 3 && strcmp(f[0], "instance") == 0 && n_inst < MAX_INSTANCES) {
            inst_fmu[n_inst] = atoi(f[1]);
            snprintf(inst_name[n_inst], sizeof inst_name[0], "%s", f[2]);
            if (inst_fmu[n_inst] < 0 || inst_fmu[n_inst] >= n_fmus) break;
            n_inst++;
        } else if (n == 5 && strcmp(f[0], "start") == 0 && n_starts < MAX_STARTS) {
            start *s = &starts[n_starts++];
            s->inst = atoi(f[1]);
            s->type = f[2][0];
            s->vr = (fmi2ValueReference)strtoul(f[3], NULL, 10);
            if (s->type == 'R') s->real = from_bits(f[4]);
            else s->integer = atoi(f[4]);
        } else if (n == 5 && strcmp(f[0], "connect") == 0 && n_links < MAX_LINKS) {
            connection *l = &links[n_links++];
            l->from.inst = atoi(f[1]);
            l->from.vr = (fmi2ValueReference)strtoul(f[2], NULL, 10);
            l->to.inst = atoi(f[3]);
            l->to.vr = (fmi2ValueReference)strtoul(f[4], NULL, 10);
        } else if (n == 3 && strcmp(f[0], "record") == 0 && n_records < MAX_LINKS) {
            records[n_records].inst = atoi(f[1]);
            records[n_records++].vr = (fmi2ValueReference)strtoul(f[2], NULL, 10);
        } else if (n == 3 && strcmp(f[0], "run") == 0) {
            n_steps = atol(f[1]);
            h = from_bits(f[2]);
        } else {
            fprintf(stderr, "%s: cannot read the line \"%s\"\n", plan_path, line);
            fclose(in);
            return 2;
        }
    }
    fclose(in);
    if (n_inst == 0 || n_steps < 0 || !(h > 0.0)) {
        fprintf(stderr, "%s: no instance or no run line\n", plan_path);
        return 2;
    }
    for (i = 0; i < n_fmus; i++)
        if (bind_fmu(&apis[i], fmu_id[i], fmu_binary[i])) return 1;
    for (i = 0; i < n_inst; i++) {
        fmu_api *f = &apis[inst_fmu[i]];
        comps[i] = f->Instantiate(inst_name[i], fmi2CoSimulation, fmu_guid[inst_fmu[i]],
                                  fmu_uri[inst_fmu[i]], &cb, fmi2False, fmi2False);
        if (comps[i] == NULL) {
            fprintf(stderr, "fmi2Instantiate(%s) failed\n", inst_name[i]);
            return 1;
        }
        CHECK(f->SetupExperiment(comps[i], fmi2False, 0.0, 0.0, fmi2False, 0.0));
    }
    for (k = 0; k < n_starts; k++) {
        start *s = &starts[k];
        fmu_api *f = &apis[inst_fmu[s->inst]];
        fmi2Boolean b = s->integer ? fmi2True : fmi2False;
        if (s->type == 'R') CHECK(f->SetReal(comps[s->inst], &s->vr, 1, &s->real));
        else if (s->type == 'I') CHECK(f->SetInteger(comps[s->inst], &s->vr, 1, &s->integer));
        else CHECK(f->SetBoolean(comps[s->inst], &s->vr, 1, &b));
    }
    for (i = 0; i < n_inst; i++) CHECK(apis[inst_fmu[i]].EnterInitializationMode(comps[i]));
    for (pass = 0; pass <= n_inst; pass++)
        for (k = 0; k < n_links; k++) {
            if (get(links[k].from.inst, links[k].from.vr, &link_values[k])) return 1;
            if (set(links[k].to.inst, links[k].to.vr, link_values[k])) return 1;
        }
    for (i = 0; i < n_inst; i++) CHECK(apis[inst_fmu[i]].ExitInitializationMode(comps[i]));
    for (k = 0; k < n_links; k++)
        if (get(links[k].from.inst, links[k].from.vr, &link_values[k])) return 1;
    out = fopen(out_path, "wb");
    row = (double *)malloc((size_t)(n_records > 0 ? n_records : 1) * sizeof *row);
    if (out == NULL || row == NULL) { fprintf(stderr, "cannot write %s\n", out_path); return 1; }
    for (step = 0; step < n_steps; step++) {
        double t = (double)step * h;
        for (k = 0; k < n_links; k++)
            if (set(links[k].to.inst, links[k].to.vr, link_values[k])) return 1;
        for (i = 0; i < n_inst; i++) {
            fmi2Status s = apis[inst_fmu[i]].DoStep(comps[i], t, h, fmi2True);
            if (s != fmi2OK) {
                fprintf(stderr, "fmi2DoStep(%s, t = %.17g) returned %d\n", inst_name[i], t,
                        (int)s);
                return 1;
            }
        }
        for (k = 0; k < n_links; k++)
            if (get(links[k].from.inst, links[k].from.vr, &link_values[k])) return 1;
        for (k = 0; k < n_records; k++)
            if (get(records[k].inst, records[k].vr, &row[k])) return 1;
        if (fwrite(row, sizeof *row, (size_t)n_records, out) != (size_t)n_records) {
            fprintf(stderr, "cannot write %s\n", out_path);
            return 1;
        }
    }
    free(row);
    if (fclose(out) != 0) { fprintf(stderr, "cannot write %s\n", out_path); return 1; }
    for (i = 0; i < n_inst; i++) {
        CHECK(apis[inst_fmu[i]].Terminate(comps[i]));
        apis[inst_fmu[i]].FreeInstance(comps[i]);
    }
    printf("%ld steps, %d instances, %d records\n", n_steps, n_inst, n_records);
    return 0;
}

int main(int argc, char **argv) {
    if (argc == 4 && strcmp(argv[1], "--plan") == 0) return plan(argv[2], argv[3]);
    return single(argc, argv);
}
