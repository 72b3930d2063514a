/* A small C host for TypedEcho (typed_echo.c), linked against its shared library, that calls
 * every fmi2 function once or more so that valgrind memcheck sees them all; exit status 0 and
 * "echo_host: all checks passed" when every value is the one typed_echo.c is written to give. */
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fmi2Functions.h"

static int failures = 0;

#define CHECK(cond) do { if (!(cond)) { printf("echo_host: FAILED %s (line %d)\n", #cond, \
    __LINE__); failures++; } } while (0)

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...)
{
    va_list args;
    (void)env;
    printf("[%s %d %s] ", name, (int)status, category);
    va_start(args, message);
    vprintf(message, args);
    va_end(args);
    printf("\n");
}

int main(void)
{
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2ValueReference vr_y = 4, vr_u = 0, vr_stop = 3, vr_steps = 2, vr_mode_out = 4;
    fmi2ValueReference vr_s_in = 0, vr_s_out = 1, vr_b_in = 0, vr_b_out = 1, vr_n_in = 0;
    fmi2Real y, u = 1.0, stop = 0.3, last;
    fmi2Integer steps, mode_out, n_in = 6;
    fmi2Boolean b_in = fmi2True, b_out, terminated;
    fmi2String s_out, s_in = "hi";
    fmi2FMUstate state = NULL, state2 = NULL;
    fmi2Byte *bytes;
    size_t size;
    char long_string[300];
    const char *cats[] = {"logAll"};
    double t = 0.0;
    int k;

    fmi2Component c = fmi2Instantiate("echo", fmi2CoSimulation,
                                      "{6f1c7c1e-2b8e-4d64-9a57-3c0d2b5e7a11}", "", &cb,
                                      fmi2False, fmi2False);
    CHECK(c != NULL);
    CHECK(fmi2Instantiate("bad", fmi2CoSimulation, "{wrong}", "", &cb, 0, 0) == NULL);
    CHECK(fmi2Instantiate("bad", fmi2ModelExchange, "{6f1c7c1e-2b8e-4d64-9a57-3c0d2b5e7a11}",
                          "", &cb, 0, 0) == NULL);
    CHECK(strcmp(fmi2GetVersion(), "2.0") == 0);
    CHECK(strcmp(fmi2GetTypesPlatform(), "default") == 0);
    CHECK(fmi2SetDebugLogging(c, fmi2True, 1, cats) == fmi2OK);
    CHECK(fmi2DoStep(c, 0.0, 0.1, fmi2True) == fmi2Error);
    CHECK(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) == fmi2OK);
    CHECK(fmi2SetReal(c, &vr_stop, 1, &stop) == fmi2OK);
    CHECK(fmi2EnterInitializationMode(c) == fmi2OK);
    CHECK(fmi2SetReal(c, &vr_u, 1, &u) == fmi2OK);
    CHECK(fmi2SetInteger(c, &vr_n_in, 1, &n_in) == fmi2OK);
    CHECK(fmi2SetBoolean(c, &vr_b_in, 1, &b_in) == fmi2OK);
    CHECK(fmi2SetString(c, &vr_s_in, 1, &s_in) == fmi2OK);
    CHECK(fmi2ExitInitializationMode(c) == fmi2OK);
    CHECK(fmi2GetReal(c, &vr_y, 1, &y) == fmi2OK && y == 2.25);
    CHECK(fmi2GetBoolean(c, &vr_b_out, 1, &b_out) == fmi2OK && b_out == fmi2False);
    CHECK(fmi2GetString(c, &vr_s_out, 1, &s_out) == fmi2OK && strcmp(s_out, "echo:hi") == 0);
    memset(long_string, 'a', sizeof long_string - 1);
    long_string[sizeof long_string - 1] = '\0';
    s_in = long_string;
    CHECK(fmi2SetString(c, &vr_s_in, 1, &s_in) == fmi2Error);
    for (k = 0; k < 2; k++, t += 0.1) CHECK(fmi2DoStep(c, t, 0.1, fmi2False) == fmi2OK);
    CHECK(fmi2GetFMUstate(c, &state) == fmi2OK);
    CHECK(fmi2GetFMUstate(c, &state) == fmi2OK);        /* overwrites the same state */
    CHECK(fmi2SerializedFMUstateSize(c, state, &size) == fmi2OK);
    bytes = (fmi2Byte *)malloc(size);
    CHECK(fmi2SerializeFMUstate(c, state, bytes, size) == fmi2OK);
    CHECK(fmi2DoStep(c, t, 0.1, fmi2False) == fmi2OK);
    CHECK(fmi2DoStep(c, t + 0.1, 0.1, fmi2False) == fmi2Discard);
    CHECK(fmi2GetBooleanStatus(c, fmi2Terminated, &terminated) == fmi2OK && terminated);
    CHECK(fmi2GetRealStatus(c, fmi2LastSuccessfulTime, &last) == fmi2OK);
    CHECK(fmi2GetIntegerStatus(c, fmi2Terminated, &steps) == fmi2Error);
    CHECK(fmi2DeSerializeFMUstate(c, bytes, size, &state2) == fmi2OK);
    CHECK(fmi2SetFMUstate(c, state2) == fmi2OK);
    CHECK(fmi2GetInteger(c, &vr_steps, 1, &steps) == fmi2OK && steps == 2);
    CHECK(fmi2GetInteger(c, &vr_mode_out, 1, &mode_out) == fmi2OK && mode_out == 3);
    CHECK(fmi2FreeFMUstate(c, &state) == fmi2OK && state == NULL);
    CHECK(fmi2FreeFMUstate(c, &state2) == fmi2OK);
    free(bytes);
    CHECK(fmi2GetDirectionalDerivative(c, NULL, 0, NULL, 0, NULL, NULL) == fmi2Error);
    CHECK(fmi2Terminate(c) == fmi2OK);
    CHECK(fmi2Reset(c) == fmi2OK);
    CHECK(fmi2SetupExperiment(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) == fmi2OK);
    fmi2FreeInstance(c);
    if (failures == 0) printf("echo_host: all checks passed\n");
    return failures == 0 ? 0 : 1;
}
