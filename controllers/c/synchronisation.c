/*
 * Trajectory synchronisation (controllers/synchronisation.py, docs/algorithms.md section 5).
 */
#include "internal.h"

#include <math.h>

/* The reference time r* in [r_low, r_high] that minimises |p_car - p_ref(r)|^2,
 *
 *     r* = argmin over r in [r_low, r_high] of (x_car - x_ref(r))^2 + (y_car - y_ref(r))^2,
 *
 * on the grid r_i = r_low + (r_high - r_low) i / n, i = 0..n, n = max(1, round((r_high -
 * r_low) / resolution)): forward of r_low only, over a bounded window. The first minimum
 * wins (numpy's argmin; a NaN distance counts as the smallest). No buffer: each grid point
 * is computed as the Python computes its array element. Fails on a grid of more than
 * SYNCHRONISE_MAX_SAMPLES points (an array the Python could not hold either). */
int synchronise(const ControllersReference *r, Point position, double r_low, double r_high,
                double resolution_s, double *r_star, char *message) {
    double n = py_max(1.0, py_round((r_high - r_low) / resolution_s));
    double best = 0.0;
    int64_t i, count;
    if (!(n <= SYNCHRONISE_MAX_SAMPLES)) {
        return fail(message, "synchronisation over [%g, %g] s: more than %g samples", r_low, r_high,
                    SYNCHRONISE_MAX_SAMPLES);
    }
    count = (int64_t)n;
    *r_star = r_low;
    for (i = 0; i <= count; i++) {
        double time = r_low + (r_high - r_low) * (double)i / n;
        Point p = reference_position(r, time);
        double dx = p.x - position.x, dy = p.y - position.y;
        double d = dx * dx + dy * dy;
        if (i == 0 || d < best || (isnan(d) && !isnan(best))) {
            best = d;
            *r_star = time;
        }
    }
    return 0;
}
