/*
 * A minimal FMI 2.0 host in C with no Python of its own, for the controller FMU (whose
 * binary embeds the Python it finds in the process: run it with libpython preloaded).
 *
 *     host_controller BINARY RESOURCES_URI TOKEN VR_X_MEAS VR_Y_MEAS VR_U1 VR_U2
 *
 * Instantiates, initializes, steps 200 x 0.01 s with x_meas = 0.1 t, y_meas = -0.2 (t the
 * step's start), and prints "u1 u2" after each step. Exit code 0 on success.
 */
#include <dlfcn.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>

#include "host_common.h"

int main(int argc, char **argv) {
    void *lib;
    Instance c;
    Fmi2 f;
    uint32_t inputs[2], outputs[2];
    double position[2], u[2];
    int k;
    if (argc != 8) {
        fprintf(stderr, "usage: host_controller BINARY RESOURCES_URI TOKEN VR_X VR_Y VR_U1 VR_U2\n");
        return 2;
    }
    lib = dlopen(argv[1], RTLD_NOW);
    if (lib == NULL) {
        fprintf(stderr, "%s\n", dlerror());
        return 3;
    }
    inputs[0] = (uint32_t)atoi(argv[4]);
    inputs[1] = (uint32_t)atoi(argv[5]);
    outputs[0] = (uint32_t)atoi(argv[6]);
    outputs[1] = (uint32_t)atoi(argv[7]);
    c = fmi2_start(lib, &f, "controller", argv[3], argv[2]);
    if (c == NULL) {
        return 4;
    }
    for (k = 0; k < 200; k++) {
        position[0] = 0.1 * (k * 0.01);
        position[1] = -0.2;
        CALL(f.set(c, inputs, 2, position));
        CALL(f.step(c, k * 0.01, 0.01, 1));
        CALL(f.get(c, outputs, 2, u));
        printf("%.17g %.17g\n", u[0], u[1]);
    }
    f.release(c);
    return 0;
}
