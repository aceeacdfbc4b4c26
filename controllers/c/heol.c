/*
 * Flatness-based tracking with the HEOL feedback (controllers/heol.py, docs/algorithms.md
 * section 2).
 *
 * With nu1 = u1 cos u2 and nu2 = u1 sin u2 the car is two integrators dx/dt = nu1,
 * dy/dt = nu2. On Dz = z - z_ref the homeostat is d(Dx)/dt = F_x + Dnu1 (same for y), and
 *
 *     Dnu1 = -(Fhat_x + K_x Dx),      Dnu2 = -(Fhat_y + K_y Dy),
 *     u1 = sqrt(nu1^2 + nu2^2),       u2 = atan2(nu2, nu1),
 *
 * with Fhat_x, Fhat_y from the algebraic estimator (alpha = 1) on (Dx, Dnu1) and (Dy, Dnu2).
 */
#include "internal.h"

#include <math.h>

void heol_init(Heol *h, const ControllersController *c, double ts, double *buffer) {
    h->gain_x = c->gain_x_per_s;
    h->gain_y = c->gain_y_per_s;
    estimator_init(&h->estimator, (int32_t)py_round(c->window_s / ts), ts, 1.0, 1.0, buffer);
}

void heol_step(Heol *h, const TrackerInputs *in, TrackerOutputs *out) {
    double dx = in->x_meas - in->x_ref;
    double dy = in->y_meas - in->y_ref;
    double fhat_x, fhat_y, dnu1, dnu2, nu1, nu2;
    estimator_estimate(&h->estimator, dx, dy, &fhat_x, &fhat_y);
    dnu1 = -(fhat_x + h->gain_x * dx);
    dnu2 = -(fhat_y + h->gain_y * dy);
    estimator_apply(&h->estimator, dnu1, dnu2);
    nu1 = in->vx_ref + dnu1;
    nu2 = in->vy_ref + dnu2;
    out->u1 = sqrt(nu1 * nu1 + nu2 * nu2);
    out->u2 = atan2(nu2, nu1);
    out->Fhat_x = fhat_x;
    out->Fhat_y = fhat_y;
}
