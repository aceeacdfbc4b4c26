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
 * is computed as the Python computes its array element. */
double synchronise(const ControllersReference *r, Point position, double r_low, double r_high,
                   double resolution_s) {
    double n = py_max(1.0, py_round((r_high - r_low) / resolution_s));
    double best_time = r_low, best = 0.0;
    int64_t i, count = (int64_t)n;
    for (i = 0; i <= count; i++) {
        double time = r_low + (r_high - r_low) * (double)i / n;
        Point p = reference_position(r, time);
        double dx = p.x - position.x, dy = p.y - position.y;
        double d = dx * dx + dy * dy;
        if (i == 0 || d < best || (isnan(d) && !isnan(best))) {
            best = d;
            best_time = time;
        }
    }
    return best_time;
}
