/*
 * A minimal FMI host in C, as an integrator's importer would be: it loads an
 * FMU binary with dlopen(RTLD_NOW) and is itself linked without the math
 * library, so a binary that does not declare libm fails to load here.
 *
 *     host_dlopen BINARY FMI_VERSION TOKEN
 *
 * Instantiates, initializes, steps 100 x 0.01 s at u1 = 1 m/s, u2 = 0.5 rad,
 * and prints "x y" at t = 1 s. Exit code 0 on success.
 */
#include <dlfcn.h>
#include <stdarg.h>
#include <stdbool.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

#include "host_common.h"

typedef int (*GetSet3)(Instance, const uint32_t[], size_t, double[], size_t);

static void logger3(void *env, int status, const char *category, const char *message) {
    (void)env;
    (void)category;
    fprintf(stderr, "[%d] %s\n", status, message);
}

static int run_fmi2(void *lib, const char *token) {
    const uint32_t inputs[] = {1, 2}, outputs[] = {4, 5};
    double u[] = {1.0, 0.5}, xy[2];
    int k;
    Fmi2 f;
    Instance c = fmi2_start(lib, &f, "plant", token, "");
    if (c == NULL) {
        return 4;
    }
    for (k = 0; k < 100; k++) {
        CALL(f.set(c, inputs, 2, u));
        CALL(f.step(c, k * 0.01, 0.01, 1));
    }
    CALL(f.get(c, outputs, 2, xy));
    printf("%.17g %.17g\n", xy[0], xy[1]);
    f.release(c);
    return 0;
}

static int run_fmi3(void *lib, const char *token) {
    Instance (*instantiate)(const char *, const char *, const char *, bool, bool, bool, bool,
                            const uint32_t[], size_t, void *,
                            void (*)(void *, int, const char *, const char *),
                            void *) = symbol(lib, "fmi3InstantiateCoSimulation");
    int (*enter)(Instance, bool, double, double, bool, double) =
        symbol(lib, "fmi3EnterInitializationMode");
    int (*leave)(Instance) = symbol(lib, "fmi3ExitInitializationMode");
    int (*step)(Instance, double, double, bool, bool *, bool *, bool *, double *) =
        symbol(lib, "fmi3DoStep");
    GetSet3 set = (GetSet3)symbol(lib, "fmi3SetFloat64");
    GetSet3 get = (GetSet3)symbol(lib, "fmi3GetFloat64");
    void (*release)(Instance) = symbol(lib, "fmi3FreeInstance");
    const uint32_t inputs[] = {1, 2}, outputs[] = {4, 5};
    double u[] = {1.0, 0.5}, xy[2], last;
    bool event, terminate, early;
    int k;
    Instance c = instantiate("plant", token, NULL, false, false, false, false, NULL, 0, NULL,
                             logger3, NULL);
    if (c == NULL) {
        return 4;
    }
    CALL(enter(c, false, 0.0, 0.0, false, 0.0));
    CALL(leave(c));
    for (k = 0; k < 100; k++) {
        CALL(set(c, inputs, 2, u, 2));
        CALL(step(c, k * 0.01, 0.01, true, &event, &terminate, &early, &last));
    }
    CALL(get(c, outputs, 2, xy, 2));
    printf("%.17g %.17g\n", xy[0], xy[1]);
    release(c);
    return 0;
}

int main(int argc, char **argv) {
    void *lib;
    if (argc != 4) {
        fprintf(stderr, "usage: host_dlopen BINARY FMI_VERSION TOKEN\n");
        return 2;
    }
    lib = dlopen(argv[1], RTLD_NOW | RTLD_LOCAL);
    if (lib == NULL) {
        fprintf(stderr, "dlopen: %s\n", dlerror());
        return 5;
    }
    return argv[2][0] == '2' ? run_fmi2(lib, argv[3]) : run_fmi3(lib, argv[3]);
}
