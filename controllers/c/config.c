/*
 * The configuration: the defaults of cosim/loop/scenario.py, and its checks where they apply
 * (with the C model's own maxima), each failure naming the setting as `table.key`.
 */
#include "internal.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

void controllers_config_defaults(ControllersConfig *config) {
    memset(config, 0, sizeof(*config));
    config->simulation.step_s = 0.01;
    config->reference.kind = CONTROLLERS_R1;
    config->reference.speed_m_per_s = 1.0;
    config->reference.amplitude_m = 3.0;
    config->reference.period_s = 20.0;
    config->reference.y_m = 0.0;
    config->reference.height_m = 4.0;
    config->reference.duration_s = 20.0;
    config->controller.kind = CONTROLLERS_HEOL;
    config->controller.gain_x_per_s = 2.0;
    config->controller.gain_y_per_s = 2.0;
    config->controller.window_s = 0.5;
    config->controller.alpha_x = 1.0;
    config->controller.alpha_y = 1.0;
    config->controller.horizon_s = 1.0;
    config->controller.weight_q = 9.0;
    config->controller.weight_r = 1.0;
    config->controller.u2_limit_rad = 1.45;
    config->controller.u1_min_m_per_s = 0.2;
    config->controller.lookahead_s = 0.5;
    config->avoidance.sensing_range_m = 4.0;
    config->avoidance.margin_m = 0.5;
    config->avoidance.lead_m = 2.0;
    config->synchronisation.enabled = 0;
    config->synchronisation.threshold_m = 0.5;
    config->synchronisation.window_s = 5.0;
    config->obstacle_count = 0;
}

size_t controllers_config_size(void) { return sizeof(ControllersConfig); }

/* A finite number, and within (low, ...) or [low, ...) as the scenario's metadata says. */
enum { ANY, POSITIVE, NON_NEGATIVE };

static int check_number(const char *name, double value, int range, char *message) {
    char shown[PY_REPR_SIZE];
    if (!isfinite(value)) {
        return fail(message, "%s: expected a finite number, got %s", name,
                    isnan(value) ? "nan" : (value > 0 ? "inf" : "-inf"));
    }
    py_repr(value, shown);
    if (range == POSITIVE && !(value > 0.0)) {
        return fail(message, "%s = %s: must be > 0", name, shown);
    }
    if (range == NON_NEGATIVE && !(value >= 0.0)) {
        return fail(message, "%s = %s: must be >= 0", name, shown);
    }
    return 0;
}

/* A window of at most CONTROLLERS_MAX_WINDOW_STEPS steps (and, for an estimator, at least 2). */
static int check_window(const char *name, double value, double step, int estimator, char *message) {
    char shown[PY_REPR_SIZE], step_shown[PY_REPR_SIZE];
    py_repr(value, shown);
    py_repr(step, step_shown);
    if (!(value / step <= CONTROLLERS_MAX_WINDOW_STEPS)) {
        return fail(message, "%s = %s: more than %d steps of %s s", name, shown,
                    CONTROLLERS_MAX_WINDOW_STEPS, step_shown);
    }
    if (estimator && py_round(value / step) < 2.0) {
        return fail(message, "%s = %s: must span at least 2 steps of %s s", name, shown,
                    step_shown);
    }
    return 0;
}

static int check_choice(const char *name, int32_t value, int32_t count, const char *choices,
                        char *message) {
    if (value < 0 || value >= count) {
        return fail(message, "%s = %d: must be one of %s", name, (int)value, choices);
    }
    return 0;
}

static int check_reference(const ControllersReference *r, char *message) {
    if (check_choice("reference.kind", r->kind, 3, "0 (R1), 1 (line), 2 (lane_change)", message) ||
        check_number("reference.speed_m_per_s", r->speed_m_per_s, POSITIVE, message)) {
        return 1;
    }
    if (r->kind == CONTROLLERS_R1) {
        return check_number("reference.amplitude_m", r->amplitude_m, ANY, message) ||
               check_number("reference.period_s", r->period_s, POSITIVE, message);
    }
    if (r->kind == CONTROLLERS_LINE) {
        return check_number("reference.y_m", r->y_m, ANY, message);
    }
    return check_number("reference.height_m", r->height_m, ANY, message) ||
           check_number("reference.duration_s", r->duration_s, POSITIVE, message);
}

static int check_controller(const ControllersController *c, double step, char *message) {
    char shown[PY_REPR_SIZE];
    if (check_choice("controller.kind", c->kind, 3, "0 (heol), 1 (mfpc), 2 (pure_pursuit)",
                     message)) {
        return 1;
    }
    if (c->kind == CONTROLLERS_HEOL) {
        return check_number("controller.gain_x_per_s", c->gain_x_per_s, POSITIVE, message) ||
               check_number("controller.gain_y_per_s", c->gain_y_per_s, POSITIVE, message) ||
               check_number("controller.window_s", c->window_s, POSITIVE, message) ||
               check_window("controller.window_s", c->window_s, step, 1, message);
    }
    if (c->kind == CONTROLLERS_PURE_PURSUIT) {
        return check_number("controller.lookahead_s", c->lookahead_s, POSITIVE, message) ||
               check_window("controller.lookahead_s", c->lookahead_s, step, 0, message);
    }
    if (check_number("controller.alpha_x", c->alpha_x, POSITIVE, message) ||
        check_number("controller.alpha_y", c->alpha_y, POSITIVE, message) ||
        check_number("controller.horizon_s", c->horizon_s, POSITIVE, message) ||
        check_number("controller.weight_q", c->weight_q, POSITIVE, message) ||
        check_number("controller.weight_r", c->weight_r, POSITIVE, message) ||
        check_number("controller.window_s", c->window_s, POSITIVE, message) ||
        check_number("controller.u2_limit_rad", c->u2_limit_rad, POSITIVE, message) ||
        check_number("controller.u1_min_m_per_s", c->u1_min_m_per_s, NON_NEGATIVE, message) ||
        check_window("controller.window_s", c->window_s, step, 1, message)) {
        return 1;
    }
    if (!(c->u2_limit_rad < PI / 2)) {
        py_repr(c->u2_limit_rad, shown);
        return fail(message, "controller.u2_limit_rad = %s: must be < %g", shown, PI / 2);
    }
    return 0;
}

/* At least 3 vertices forming a strictly convex polygon of positive area (either orientation:
 * init makes it counter-clockwise, as the scenario parser does). */
static int check_polygon(int32_t i, const ControllersObstacle *o, char *message) {
    char name[64];
    int32_t j, n = o->vertex_count, positive = 0, negative = 0;
    if (n < 3) {
        return fail(message, "obstacle[%d].vertex_count = %d: a polygon needs at least 3 vertices",
                    (int)i, (int)n);
    }
    if (n > CONTROLLERS_MAX_VERTICES) {
        return fail(message, "obstacle[%d].vertex_count = %d: more than the %d vertices allowed",
                    (int)i, (int)n, CONTROLLERS_MAX_VERTICES);
    }
    for (j = 0; j < n; j++) {
        snprintf(name, sizeof(name), "obstacle[%d].vertex[%d].x", (int)i, (int)j);
        if (check_number(name, o->vertex[j].x, ANY, message)) {
            return 1;
        }
        snprintf(name, sizeof(name), "obstacle[%d].vertex[%d].y", (int)i, (int)j);
        if (check_number(name, o->vertex[j].y, ANY, message)) {
            return 1;
        }
    }
    for (j = 0; j < n; j++) {
        ControllersVertex a = o->vertex[j], b = o->vertex[(j + 1) % n], c = o->vertex[(j + 2) % n];
        double turn = (b.x - a.x) * (c.y - b.y) - (b.y - a.y) * (c.x - b.x);
        positive += turn > 0;
        negative += turn < 0;
    }
    if (positive != n && negative != n) {
        return fail(message,
                    "obstacle[%d]: the polygon is not strictly convex (or has repeated "
                    "or aligned vertices)",
                    (int)i);
    }
    return 0;
}

static int check_obstacle(int32_t i, const ControllersObstacle *o, char *message) {
    char name[64];
    snprintf(name, sizeof(name), "obstacle[%d].kind", (int)i);
    if (check_choice(name, o->kind, 2, "0 (circle), 1 (polygon)", message)) {
        return 1;
    }
    if (o->kind == CONTROLLERS_POLYGON) {
        return check_polygon(i, o, message);
    }
    snprintf(name, sizeof(name), "obstacle[%d].center_x", (int)i);
    if (check_number(name, o->center_x, ANY, message)) {
        return 1;
    }
    snprintf(name, sizeof(name), "obstacle[%d].center_y", (int)i);
    if (check_number(name, o->center_y, ANY, message)) {
        return 1;
    }
    snprintf(name, sizeof(name), "obstacle[%d].radius", (int)i);
    return check_number(name, o->radius, POSITIVE, message);
}

int controllers_config_check(const ControllersConfig *config, char *message) {
    const ControllersSynchronisation *sync = &config->synchronisation;
    const ControllersAvoidance *avoidance = &config->avoidance;
    double step = config->simulation.step_s;
    char shown[PY_REPR_SIZE];
    int32_t i;
    if (check_number("simulation.step_s", step, POSITIVE, message)) {
        return 1;
    }
    if (!(HORIZON_SAMPLES(step) <= CONTROLLERS_MAX_HORIZON_SAMPLES)) {
        py_repr(step, shown);
        return fail(message,
                    "simulation.step_s = %s: the planner's 20 s horizon would take more "
                    "than %d samples (step_s >= 1e-4 s)",
                    shown, CONTROLLERS_MAX_HORIZON_SAMPLES);
    }
    if (check_reference(&config->reference, message) ||
        check_controller(&config->controller, step, message) ||
        check_number("avoidance.sensing_range_m", avoidance->sensing_range_m, POSITIVE, message) ||
        check_number("avoidance.margin_m", avoidance->margin_m, NON_NEGATIVE, message) ||
        check_number("avoidance.lead_m", avoidance->lead_m, NON_NEGATIVE, message) ||
        check_choice("synchronisation.enabled", sync->enabled, 2, "0, 1", message) ||
        check_number("synchronisation.threshold_m", sync->threshold_m, POSITIVE, message) ||
        check_number("synchronisation.window_s", sync->window_s, POSITIVE, message) ||
        check_window("synchronisation.window_s", sync->window_s, step, 0, message)) {
        return 1;
    }
    if (config->obstacle_count < 0 || config->obstacle_count > CONTROLLERS_MAX_OBSTACLES) {
        return fail(message, "obstacle_count = %d: must be 0 to %d (the most obstacles allowed)",
                    (int)config->obstacle_count, CONTROLLERS_MAX_OBSTACLES);
    }
    for (i = 0; i < config->obstacle_count; i++) {
        if (check_obstacle(i, &config->obstacle[i], message)) {
            return 1;
        }
    }
    return 0;
}
