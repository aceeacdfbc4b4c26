/*
 * Pure pursuit, a classical baseline (controllers/pure_pursuit.py): the lookahead point is
 * where the active reference will be in T_la seconds, p_la = p_ref + T_la v_ref; the car heads
 * straight for it and would reach it in T_la:
 *
 *     u2 = atan2(y_la - y, x_la - x),      u1 = |p_la - p| / T_la.
 *
 * No mismatch estimate: Fhat_x and Fhat_y are 0 (the Python block has no such outputs).
 */
#include "internal.h"

#include <math.h>

void pure_pursuit_init(PurePursuit *p, const ControllersController *c) {
    p->lookahead = c->lookahead_s;
}

void pure_pursuit_step(const PurePursuit *p, const TrackerInputs *in, TrackerOutputs *out) {
    double dx = in->x_ref + p->lookahead * in->vx_ref - in->x_meas;
    double dy = in->y_ref + p->lookahead * in->vy_ref - in->y_meas;
    out->u1 = sqrt(dx * dx + dy * dy) / p->lookahead;
    out->u2 = atan2(dy, dx);
    out->Fhat_x = 0.0;
    out->Fhat_y = 0.0;
}
