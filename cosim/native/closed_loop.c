/*
 * The closed loop of a scenario run, compiled (closed_loop.h says the schedule).
 */
#include "closed_loop.h"

#include "model.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#define MESSAGE CONTROLLERS_MESSAGE_LENGTH

/* A one-line message in the caller's buffer; returns the steps recorded. */
static int64_t stop(char *message, int64_t recorded, const char *what) {
    snprintf(message, MESSAGE, "%s", what);
    return recorded;
}

/* The plant at its start: the defaults, the parameters set as the master sets them at
 * initialization (each checked by the model), the state started from x0, y0. */
static int start_plant(DubinsModel *m, const ClosedLoopRun *run, char *message) {
    const struct {
        uint32_t vr;
        double value;
    } reals[] = {{VR_X0, run->x0}, {VR_Y0, run->y0}, {VR_P_AMPLITUDE, run->p_amplitude},
                 {VR_P_HOLD, run->p_hold}, {VR_NOISE_STD, run->noise_std}};
    size_t i;
    dubins_set_defaults(m);
    dubins_start(m, 0.0);
    for (i = 0; i < sizeof(reals) / sizeof(reals[0]); i++) {
        if (dubins_set_float64(m, reals[i].vr, reals[i].value, 1, message)) {
            return 1;
        }
    }
    return dubins_set_int32(m, VR_P_SEED, run->p_seed, 1, message) ||
           dubins_set_int32(m, VR_NOISE_SEED, run->noise_seed, 1, message);
}

/* Step 1: the plant's outputs at t_k, the position within its bound. */
static int read_plant(const DubinsModel *m, double bound, double *x, double *y, double *x_meas,
                      double *y_meas, char *message) {
    char text[MESSAGE];
    if (dubins_get_float64(m, VR_X, x, message) || dubins_get_float64(m, VR_Y, y, message) ||
        dubins_get_float64(m, VR_X_MEAS, x_meas, message) ||
        dubins_get_float64(m, VR_Y_MEAS, y_meas, message)) {
        return 1;
    }
    if (!(fabs(*x) <= bound) || !(fabs(*y) <= bound)) { /* NaN fails too */
        const char *name = !(fabs(*x) <= bound) ? "x" : "y";
        snprintf(text, sizeof(text), "signal %s = %g m is beyond the bound of %g m: the system diverged",
                 name, !(fabs(*x) <= bound) ? *x : *y, bound);
        snprintf(message, MESSAGE, "%s", text);
        return 1;
    }
    return 0;
}

int64_t closed_loop_run(const ClosedLoopRun *run, const ControllersConfig *config, void *memory,
                        size_t memory_size, ClosedLoopSignals *out, char *message) {
    DubinsModel plant;
    ControllersOutputs o;
    Controllers *c;
    double h = run->step_s, held_u1 = 0.0, held_u2 = 0.0;
    int64_t k;
    if (run->n_steps < 0 || !(h > 0.0)) {
        return stop(message, 0, "the run needs n_steps >= 0 and step_s > 0");
    }
    if (start_plant(&plant, run, message)) {
        return 0;
    }
    c = controllers_init(memory, memory_size, config, message);
    if (c == NULL) {
        return 0;
    }
    for (k = 0; k <= run->n_steps; k++) {
        double t = (double)k * h, x, y, x_meas, y_meas, u1, u2;
        if (read_plant(&plant, run->position_bound_m, &x, &y, &x_meas, &y_meas, message) ||
            controllers_step(c, k, x_meas, y_meas, &o, message)) {
            return k;
        }
        if (run->schedule == CLOSED_LOOP_JACOBI) { /* what the tracker computed at k - 1 */
            u1 = held_u1;
            u2 = held_u2;
            held_u1 = o.u1;
            held_u2 = o.u2;
        } else {
            u1 = o.u1;
            u2 = o.u2;
        }
        if (!isfinite(u1) || !isfinite(u2)) {
            snprintf(message, MESSAGE, "non-finite command u1 = %g, u2 = %g for the plant at t = %.2f s",
                     u1, u2, t);
            return k;
        }
        out->x[k] = x;
        out->y[k] = y;
        out->u1[k] = u1;
        out->u2[k] = u2;
        out->x_ref[k] = o.x_ref;
        out->y_ref[k] = o.y_ref;
        out->tau[k] = o.tau;
        out->mode[k] = o.mode;
        if (k < run->n_steps) {
            if (dubins_set_float64(&plant, VR_U1, u1, 0, message) ||
                dubins_set_float64(&plant, VR_U2, u2, 0, message) ||
                dubins_do_step(&plant, t, h, message)) {
                return k + 1;
            }
        }
    }
    message[0] = '\0';
    return run->n_steps + 1;
}

size_t closed_loop_run_size(void) { return sizeof(ClosedLoopRun); }

size_t closed_loop_signals_size(void) { return sizeof(ClosedLoopSignals); }
