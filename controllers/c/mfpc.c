/*
 * Model-free predictive control (controllers/mfpc.py, docs/algorithms.md section 3).
 *
 * Per axis an ultra-local model on the tracking error e = z - z_ref,
 *
 *     d(e_x)/dt = F_x + alpha_x u1,     d(e_y)/dt = F_y + alpha_y u2,
 *
 * F estimated by the algebraic estimator on (e, u), and the receding-horizon optimum of
 * int_0^H (q e^2 + r u^2) dt with e(H) = 0 over a constant horizon H, in closed form, under
 * the constraints |u2| <= u2_limit and u1 >= u1_min. Until the estimator's window is full,
 * Fhat is the reference's own motion, -dz_ref/dt from the last two reference samples.
 */
#include "internal.h"

#include <math.h>

/* lambda coth(lambda H), lambda = alpha sqrt(q / r). */
double mfpc_gain(double alpha, double horizon_s, double weight_q, double weight_r) {
    double lam = alpha * sqrt(weight_q / weight_r);
    return lam / tanh(lam * horizon_s);
}

/* u = -(lambda coth(lambda H) e + Fhat) / alpha: with e(H) = 0 the optimum is
 * e(t) = e0 sinh(lambda (H - t)) / sinh(lambda H), whose slope at t = 0 is F + alpha u. */
double mfpc_command(double e, double fhat, double alpha, double gain) {
    return -(gain * e + fhat) / alpha;
}

/* u1 = max(floor, -(lambda coth(lambda H) e + Fhat) / alpha): the receding-horizon optimum
 * under u >= floor over the horizon (docs/algorithms.md section 3 derives it). */
double mfpc_speed(double e, double fhat, double alpha, double gain, double floor_) {
    return py_max(floor_, mfpc_command(e, fhat, alpha, gain));
}

void mfpc_init(Mfpc *m, const ControllersController *c, double ts, double *buffer) {
    m->alpha_x = c->alpha_x;
    m->alpha_y = c->alpha_y;
    m->u2_limit = c->u2_limit_rad;
    m->u1_min = c->u1_min_m_per_s;
    m->ts = ts;
    m->gain_x = mfpc_gain(c->alpha_x, c->horizon_s, c->weight_q, c->weight_r);
    m->gain_y = mfpc_gain(c->alpha_y, c->horizon_s, c->weight_q, c->weight_r);
    m->previous_x = 0.0;
    m->previous_y = 0.0;
    m->has_previous = 0;
    m->unused = 0;
    estimator_init(&m->estimator, (int32_t)py_round(c->window_s / ts), ts, c->alpha_x, c->alpha_y,
                   buffer);
}

void mfpc_step(Mfpc *m, const TrackerInputs *in, TrackerOutputs *out) {
    double ex = in->x_meas - in->x_ref;
    double ey = in->y_meas - in->y_ref;
    double fhat_x, fhat_y, u1, u2;
    estimator_estimate(&m->estimator, ex, ey, &fhat_x, &fhat_y);
    if (!estimator_full(&m->estimator)) {
        double px = m->has_previous ? m->previous_x : in->x_ref;
        double py = m->has_previous ? m->previous_y : in->y_ref;
        fhat_x = -(in->x_ref - px) / m->ts;
        fhat_y = -(in->y_ref - py) / m->ts;
        m->previous_x = in->x_ref;
        m->previous_y = in->y_ref;
        m->has_previous = 1;
    }
    u1 = mfpc_speed(ex, fhat_x, m->alpha_x, m->gain_x, m->u1_min);
    u2 = py_min(py_max(mfpc_command(ey, fhat_y, m->alpha_y, m->gain_y), -m->u2_limit), m->u2_limit);
    estimator_apply(&m->estimator, u1, u2);
    out->u1 = u1;
    out->u2 = u2;
    out->Fhat_x = fhat_x;
    out->Fhat_y = fhat_y;
}
