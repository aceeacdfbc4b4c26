/*
 * Reference trajectories t -> (x_ref, y_ref, dx_ref/dt, dy_ref/dt) (controllers/references.py,
 * docs/algorithms.md section 7).
 */
#include "internal.h"

#include <math.h>

/* The lane change's s = t / D clamped to [0, 1], as min(max(t / D, 0.0), 1.0). */
static double lane_change_s(const ControllersReference *r, double t) {
    return py_min(py_max(t / r->duration_s, 0.0), 1.0);
}

/* H (3 s^2 - 2 s^3), the powers as products. */
static double lane_change_y(const ControllersReference *r, double s) {
    return r->height_m * (3.0 * (s * s) - 2.0 * (s * s * s));
}

/* Sinusoid (R1): x = v t, y = A sin(w t), w = 2 pi / P; dy/dt = A w cos(w t).
 * Line: x = v t, y = y0.
 * LaneChange: x = v t, y = H (3 s^2 - 2 s^3), dy/dt = H 6 s (1 - s) / D while 0 < t / D < 1. */
void reference_at(const ControllersReference *r, double t, double *x, double *y, double *vx,
                  double *vy) {
    *x = r->speed_m_per_s * t;
    *vx = r->speed_m_per_s;
    if (r->kind == CONTROLLERS_R1) {
        double w = 2.0 * PI / r->period_s;
        *y = r->amplitude_m * sin(w * t);
        *vy = r->amplitude_m * w * cos(w * t);
    } else if (r->kind == CONTROLLERS_LINE) {
        *y = r->y_m;
        *vy = 0.0;
    } else {
        double q = t / r->duration_s;
        double s = lane_change_s(r, t);
        int inside = 0.0 < q && q < 1.0;
        *y = lane_change_y(r, s);
        *vy = inside ? r->height_m * 6.0 * s * (1.0 - s) / r->duration_s : 0.0;
    }
}

/* The position at t, as one element of `positions` computes it (for R1: A sin(w t) with the
 * C library's sine, which is what math.sin gives the Python). */
Point reference_position(const ControllersReference *r, double t) {
    Point p;
    p.x = r->speed_m_per_s * t;
    if (r->kind == CONTROLLERS_R1) {
        double w = 2.0 * PI / r->period_s;
        p.y = r->amplitude_m * sin(w * t);
    } else if (r->kind == CONTROLLERS_LINE) {
        p.y = r->y_m;
    } else {
        p.y = lane_change_y(r, lane_change_s(r, t));
    }
    return p;
}
