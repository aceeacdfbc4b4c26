/*
 * Drives the FMI 2.0 layer directly, for a run under AddressSanitizer and
 * UndefinedBehaviorSanitizer: steps, FMU state get/set/serialize/deserialize,
 * bad calls, reset and free. Exit code 0 when every check holds.
 */
#include "fmi2Functions.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "instantiation_token.h"

#define TOKEN DUBINS_INSTANTIATION_TOKEN
#define CHECK(condition)                                                                           \
    do {                                                                                           \
        if (!(condition)) {                                                                        \
            fprintf(stderr, "check failed at line %d: %s\n", __LINE__, #condition);                \
            exit(1);                                                                               \
        }                                                                                          \
    } while (0)

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String format, ...) {
    va_list args;
    (void)env;
    (void)category;
    printf("[%s %d] ", name, (int)status);
    va_start(args, format);
    vprintf(format, args);
    va_end(args);
    printf("\n");
}

static const fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};

static fmi2Component initialized(void) {
    fmi2Component c = fmi2Instantiate("plant", fmi2CoSimulation, TOKEN, "", &callbacks, 0, 0);
    const fmi2ValueReference vr[] = {11, 13};
    const fmi2Real values[] = {0.5, 0.1};
    CHECK(c != NULL);
    CHECK(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0) == fmi2OK);
    CHECK(fmi2EnterInitializationMode(c) == fmi2OK);
    CHECK(fmi2SetReal(c, vr, 2, values) == fmi2OK);
    CHECK(fmi2ExitInitializationMode(c) == fmi2OK);
    return c;
}

static void step(fmi2Component c, int first, int last, double out[5]) {
    const fmi2ValueReference in_vr[] = {1, 2}, out_vr[] = {4, 5, 6, 7, 8};
    int k;
    for (k = first; k < last; k++) {
        const fmi2Real u[] = {1.0 + 0.5 * sin(0.05 * k), 0.8 * sin(0.013 * k)};
        CHECK(fmi2SetReal(c, in_vr, 2, u) == fmi2OK);
        CHECK(fmi2DoStep(c, k * 0.01, 0.01, fmi2True) == fmi2OK);
        CHECK(fmi2GetReal(c, out_vr, 5, out) == fmi2OK);
    }
}

int main(void) {
    fmi2Component a = initialized(), b = initialized();
    fmi2FMUstate saved = NULL, restored = NULL;
    fmi2Byte *buffer;
    size_t size = 0;
    double first[5], again[5];
    const fmi2ValueReference vr_u1[] = {1}, vr_seed[] = {14};
    const fmi2Real nan_value[] = {NAN};
    fmi2Integer seed[1];

    CHECK(fmi2Instantiate("x", fmi2ModelExchange, TOKEN, "", &callbacks, 0, 0) == NULL);
    CHECK(fmi2Instantiate("x", fmi2CoSimulation, TOKEN, "", NULL, 0, 0) == NULL);
    step(a, 0, 500, first);
    CHECK(fmi2GetFMUstate(a, &saved) == fmi2OK);
    step(a, 500, 1000, first);
    CHECK(fmi2SerializedFMUstateSize(a, saved, &size) == fmi2OK);
    buffer = (fmi2Byte *)malloc(size);
    CHECK(buffer != NULL);
    CHECK(fmi2SerializeFMUstate(a, saved, buffer, size) == fmi2OK);
    CHECK(fmi2DeSerializeFMUstate(b, buffer, size, &restored) == fmi2OK);
    CHECK(fmi2SetFMUstate(b, restored) == fmi2OK);
    step(b, 500, 1000, again);
    CHECK(memcmp(first, again, sizeof(first)) == 0);
    free(buffer);
    CHECK(fmi2FreeFMUstate(a, &saved) == fmi2OK);
    CHECK(fmi2FreeFMUstate(b, &restored) == fmi2OK);

    CHECK(fmi2SetReal(b, vr_u1, 1, nan_value) == fmi2Error);
    CHECK(fmi2DoStep(b, 10.0, 0.01, fmi2True) == fmi2Error);
    CHECK(fmi2GetInteger(b, vr_seed, 1, seed) == fmi2OK && seed[0] == 1);
    CHECK(fmi2Reset(b) == fmi2OK);
    CHECK(fmi2GetInteger(b, NULL, 1, seed) == fmi2Error);
    CHECK(fmi2Reset(b) == fmi2OK);
    CHECK(fmi2DoStep(b, 0.0, 0.01, fmi2True) == fmi2Error);
    CHECK(fmi2DoStep(NULL, 0.0, 0.01, fmi2True) == fmi2Error);

    fmi2FreeInstance(a);
    fmi2FreeInstance(b);
    fmi2FreeInstance(NULL);
    printf("ok\n");
    return 0;
}
