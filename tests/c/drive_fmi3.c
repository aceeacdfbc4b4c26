/*
 * Drives the FMI 3.0 layer directly, for a run under AddressSanitizer and
 * UndefinedBehaviorSanitizer: two instances, steps of varying size, FMU state
 * get/set/serialize/deserialize, bad calls, reset and free. Exit code 0 when
 * every check holds.
 */
#include "fmi3Functions.h"

#include <math.h>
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

static int n_errors_logged = 0;

static void log_message(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category,
                        fmi3String message) {
    (void)env;
    (void)category;
    if (status >= fmi3Error) {
        n_errors_logged++;
    }
    printf("[%d] %s\n", (int)status, message);
}

static fmi3Instance instantiate(const char *name) {
    return fmi3InstantiateCoSimulation(name, TOKEN, NULL, fmi3False, fmi3False, fmi3False, fmi3False,
                                       NULL, 0, NULL, log_message, NULL);
}

static void initialize(fmi3Instance c) {
    const fmi3ValueReference vr[] = {11, 12, 13};
    const fmi3Float64 values[] = {0.5, 0.37, 0.1};
    const fmi3ValueReference seed_vr[] = {14};
    const fmi3Int32 seed[] = {7};
    CHECK(fmi3EnterInitializationMode(c, fmi3False, 0.0, 0.0, fmi3False, 0.0) == fmi3OK);
    CHECK(fmi3SetFloat64(c, vr, 3, values, 3) == fmi3OK);
    CHECK(fmi3SetInt32(c, seed_vr, 1, seed, 1) == fmi3OK);
    CHECK(fmi3ExitInitializationMode(c) == fmi3OK);
}

static void restart(fmi3Instance c) {
    CHECK(fmi3Reset(c) == fmi3OK);
    initialize(c);
}

static void step(fmi3Instance c, int first, int last, double *t, double out[5]) {
    const fmi3ValueReference in_vr[] = {1, 2};
    const fmi3ValueReference out_vr[] = {4, 5, 6, 7, 8};
    fmi3Boolean event, terminate, early;
    fmi3Float64 last_time;
    int k;
    for (k = first; k < last; k++) {
        const fmi3Float64 u[] = {1.0 + 0.5 * sin(0.05 * k), 0.8 * sin(0.013 * k)};
        double h = (k % 3 == 0) ? 0.004 : 0.01;
        CHECK(fmi3SetFloat64(c, in_vr, 2, u, 2) == fmi3OK);
        CHECK(fmi3DoStep(c, *t, h, fmi3True, &event, &terminate, &early, &last_time) == fmi3OK);
        *t += h;
        CHECK(fmi3GetFloat64(c, out_vr, 5, out, 5) == fmi3OK);
    }
}

int main(void) {
    fmi3Instance a = instantiate("a"), b = instantiate("b");
    fmi3FMUState saved = NULL, restored = NULL;
    fmi3Byte *buffer;
    size_t size = 0;
    double t = 0.0, t_saved, first[5], again[5], other[5];
    const fmi3ValueReference vr_u1[] = {1}, unknown[] = {999};
    const fmi3Float64 nan_value[] = {NAN};
    fmi3Float64 value[1];

    CHECK(a != NULL && b != NULL);
    CHECK(instantiate(NULL) == NULL);
    CHECK(fmi3InstantiateCoSimulation("x", "{wrong}", NULL, 0, 0, 0, 0, NULL, 0, NULL, log_message,
                                      NULL) == NULL);
    initialize(a);
    initialize(b);

    step(a, 0, 500, &t, first);
    t_saved = t;
    CHECK(fmi3GetFMUState(a, &saved) == fmi3OK);
    CHECK(fmi3GetFMUState(a, &saved) == fmi3OK); /* reuses the state */
    step(a, 500, 1000, &t, first);
    CHECK(fmi3SetFMUState(a, saved) == fmi3OK);
    t = t_saved;
    step(a, 500, 1000, &t, again);
    CHECK(memcmp(first, again, sizeof(first)) == 0);

    /* serialize a's saved state and restore it into b */
    CHECK(fmi3SerializedFMUStateSize(a, saved, &size) == fmi3OK);
    buffer = (fmi3Byte *)malloc(size);
    CHECK(buffer != NULL);
    CHECK(fmi3SerializeFMUState(a, saved, buffer, size) == fmi3OK);
    CHECK(fmi3SerializeFMUState(a, saved, buffer, size - 1) == fmi3Error);
    CHECK(fmi3Reset(a) == fmi3OK);
    CHECK(fmi3DeserializeFMUState(b, buffer, size, &restored) == fmi3OK);
    CHECK(fmi3DeserializeFMUState(b, buffer, size / 2, &restored) == fmi3Error);
    restart(b);
    CHECK(fmi3SetFMUState(b, restored) == fmi3OK);
    t = t_saved;
    step(b, 500, 1000, &t, other);
    CHECK(memcmp(first, other, sizeof(first)) == 0);
    free(buffer);
    CHECK(fmi3FreeFMUState(b, &restored) == fmi3OK && restored == NULL);
    CHECK(fmi3FreeFMUState(b, &saved) == fmi3OK);

    /* bad calls: each an error with a message, none a crash; reset after each */
    n_errors_logged = 0;
    CHECK(fmi3SetFloat64(b, vr_u1, 1, nan_value, 1) == fmi3Error);
    restart(b);
    CHECK(fmi3GetFloat64(b, unknown, 1, value, 1) == fmi3Error);
    restart(b);
    CHECK(fmi3GetFloat64(b, NULL, 1, value, 1) == fmi3Error);
    restart(b);
    CHECK(fmi3GetFloat64(b, vr_u1, 1, NULL, 1) == fmi3Error);
    restart(b);
    CHECK(fmi3GetFloat64(b, vr_u1, 1, value, 2) == fmi3Error);
    restart(b);
    CHECK(fmi3DoStep(b, 0.0, 0.01, fmi3True, NULL, NULL, NULL, NULL) == fmi3Error);
    restart(b);
    CHECK(fmi3GetFMUState(b, NULL) == fmi3Error);
    restart(b);
    CHECK(fmi3DeserializeFMUState(b, NULL, 10, &restored) == fmi3Error);
    restart(b);
    CHECK(fmi3EnterEventMode(b) == fmi3Error);
    CHECK(fmi3DoStep(NULL, 0.0, 0.01, fmi3True, NULL, NULL, NULL, NULL) == fmi3Error);
    CHECK(n_errors_logged == 9);

    fmi3FreeInstance(a);
    fmi3FreeInstance(b); /* in the error state */
    fmi3FreeInstance(NULL);
    printf("ok\n");
    return 0;
}
