/*
 * The chain of blocks (cosim/loop/blocks.py: controller_blocks and ControllerChain): the
 * sensor, the planner and the tracker of a config, in one block of the caller's memory, stepped
 * in that order at each step from the measured position, each reading the outputs of the
 * blocks before it at the same step.
 *
 * The memory: the head (struct Controllers: the config and every block's fixed-size state),
 * then the buffers whose size depends on the config (the estimator's window, the sensor's
 * text, the bypass's points and text), which end the state; then the planner's work space,
 * which is not state. Offsets are self-relative (internal.h), so the state is plain bytes.
 */
#include "internal.h"

#include <math.h>
#include <stddef.h>
#include <string.h>

#define FORMAT_VERSION 1u
#define BYTE_ORDER_MARK 0x01020304u

typedef struct {
    int32_t kind;
    int32_t unused;
    Heol heol;
    Mfpc mfpc;
    PurePursuit pure_pursuit;
} Tracker;

struct Controllers {
    char magic[4]; /* "DUBC" */
    uint32_t format_version;
    uint32_t byte_order;      /* BYTE_ORDER_MARK as written by this machine */
    uint32_t head_size;       /* sizeof(Controllers) */
    uint64_t state_size;      /* bytes of the state: the head and the state buffers */
    uint64_t memory_size;     /* bytes the instance needs: the state and the work space */
    uint64_t memory_capacity; /* bytes the caller gave (kept across a restore) */
    ControllersConfig config;
    Sensor sensor;
    Planner planner;
    Tracker tracker;
};

static const char MAGIC[4] = {'D', 'U', 'B', 'C'};

/* Byte offsets from the start of the memory, and sizes, from a (checked) config. */
typedef struct {
    size_t estimator, report, planner_state, state_end, work, memory_end;
    size_t report_capacity;
    int32_t window_steps; /* N of the estimator (0: pure pursuit has none) */
    PlannerSizes planner;
} Layout;

static size_t round_up(size_t bytes) { return (bytes + 15) / 16 * 16; }

static int has_estimator(const ControllersConfig *config) {
    return config->controller.kind != CONTROLLERS_PURE_PURSUIT;
}

static void layout_of(const ControllersConfig *config, Layout *l) {
    size_t at = round_up(sizeof(Controllers));
    l->window_steps =
        has_estimator(config)
            ? (int32_t)py_round(config->controller.window_s / config->simulation.step_s)
            : 0;
    planner_sizes(config, &l->planner);
    l->report_capacity = sensor_report_capacity(config);
    l->estimator = at;
    if (has_estimator(config)) {
        at += round_up(estimator_buffer_doubles(l->window_steps) * sizeof(double));
    }
    l->report = at;
    at += round_up(l->report_capacity);
    l->planner_state = at;
    at += planner_state_bytes(&l->planner);
    l->state_end = at;
    l->work = at;
    at += planner_work_bytes(&l->planner);
    l->memory_end = at;
}

static void normalise(ControllersConfig *config);

size_t controllers_memory_size(const ControllersConfig *config) {
    char message[CONTROLLERS_MESSAGE_LENGTH];
    ControllersConfig normal;
    Layout l;
    if (controllers_config_check(config, message)) {
        return 0;
    }
    normal = *config;
    normalise(&normal);
    layout_of(&normal, &l);
    return l.memory_end;
}

size_t controllers_outputs_size(void) { return sizeof(ControllersOutputs); }

/* The config as the blocks see it: polygons counter-clockwise (reversed if clockwise, as
 * cosim/loop/scenario.py makes them). */
static void normalise(ControllersConfig *config) {
    int32_t i, j;
    for (i = 0; i < config->obstacle_count; i++) {
        ControllersObstacle *o = &config->obstacle[i];
        ControllersVertex a, b, c;
        if (o->kind != CONTROLLERS_POLYGON) {
            continue;
        }
        a = o->vertex[0];
        b = o->vertex[1];
        c = o->vertex[2];
        if ((b.x - a.x) * (c.y - b.y) - (b.y - a.y) * (c.x - b.x) < 0) {
            for (j = 0; j < o->vertex_count / 2; j++) {
                ControllersVertex v = o->vertex[j];
                o->vertex[j] = o->vertex[o->vertex_count - 1 - j];
                o->vertex[o->vertex_count - 1 - j] = v;
            }
        }
    }
}

Controllers *controllers_init(void *memory, size_t memory_size, const ControllersConfig *config,
                              char *message) {
    unsigned char *base = memory;
    Controllers *c = memory;
    Layout l;
    if (controllers_config_check(config, message)) {
        return NULL;
    }
    if (memory == NULL || (uintptr_t)memory % 8 != 0) {
        fail(message, "controllers_init: the memory must be 8-byte aligned");
        return NULL;
    }
    l.memory_end = controllers_memory_size(config);
    if (memory_size < l.memory_end) {
        fail(message, "controllers_init: %lu bytes of memory given, %lu needed",
             (unsigned long)memory_size, (unsigned long)l.memory_end);
        return NULL;
    }
    memset(memory, 0, l.memory_end);
    c->config = *config;
    normalise(&c->config);
    layout_of(&c->config, &l);
    memcpy(c->magic, MAGIC, sizeof(MAGIC));
    c->format_version = FORMAT_VERSION;
    c->byte_order = BYTE_ORDER_MARK;
    c->head_size = (uint32_t)sizeof(Controllers);
    c->state_size = l.state_end;
    c->memory_size = l.memory_end;
    c->memory_capacity = memory_size;
    sensor_init(&c->sensor, &c->config, (char *)(base + l.report), l.report_capacity);
    planner_init(&c->planner, &c->config, base + l.planner_state, base + l.work);
    c->tracker.kind = c->config.controller.kind;
    if (c->tracker.kind == CONTROLLERS_HEOL) {
        heol_init(&c->tracker.heol, &c->config.controller, c->config.simulation.step_s,
                  (double *)(void *)(base + l.estimator));
    } else if (c->tracker.kind == CONTROLLERS_MFPC) {
        mfpc_init(&c->tracker.mfpc, &c->config.controller, c->config.simulation.step_s,
                  (double *)(void *)(base + l.estimator));
    } else {
        pure_pursuit_init(&c->tracker.pure_pursuit, &c->config.controller);
    }
    return c;
}

const ControllersConfig *controllers_config(const Controllers *c) { return &c->config; }

/* ---- the step ------------------------------------------------------------------------- */

int controllers_step(Controllers *c, int64_t k, double x_meas, double y_meas,
                     ControllersOutputs *outputs, char *message) {
    double t;
    Point position;
    PlannerOutputs planned;
    TrackerInputs in;
    TrackerOutputs commanded;
    if (k < 0) {
        return fail(message, "controllers_step: step index k = %lld must be >= 0", (long long)k);
    }
    if (!isfinite(x_meas) || !isfinite(y_meas)) {
        return fail(message, "controllers_step: x_meas = %g, y_meas = %g must be finite", x_meas,
                    y_meas);
    }
    t = (double)k * c->config.simulation.step_s;
    position.x = x_meas;
    position.y = y_meas;
    if (sensor_step(&c->sensor, &c->config, position, message) ||
        planner_step(&c->planner, &c->config, &c->sensor, k, t, position, &planned, message)) {
        return 1;
    }
    in.x_meas = x_meas;
    in.y_meas = y_meas;
    in.x_ref = planned.x_ref;
    in.y_ref = planned.y_ref;
    in.vx_ref = planned.vx_ref;
    in.vy_ref = planned.vy_ref;
    if (c->tracker.kind == CONTROLLERS_HEOL) {
        heol_step(&c->tracker.heol, &in, &commanded);
    } else if (c->tracker.kind == CONTROLLERS_MFPC) {
        mfpc_step(&c->tracker.mfpc, &in, &commanded);
    } else {
        pure_pursuit_step(&c->tracker.pure_pursuit, &in, &commanded);
    }
    outputs->n_detected = c->sensor.n_seen;
    outputs->detected = sensor_report(&c->sensor);
    outputs->detected_length = (size_t)c->sensor.report_length;
    outputs->x_ref = planned.x_ref;
    outputs->y_ref = planned.y_ref;
    outputs->vx_ref = planned.vx_ref;
    outputs->vy_ref = planned.vy_ref;
    outputs->u1_ref = planned.u1_ref;
    outputs->u2_ref = planned.u2_ref;
    outputs->tau = planned.tau;
    outputs->mode = planned.mode;
    outputs->obstacle = planned.obstacle;
    outputs->path = planner_path(&c->planner);
    outputs->path_length = planner_path_length(&c->planner);
    outputs->u1 = commanded.u1;
    outputs->u2 = commanded.u2;
    outputs->Fhat_x = commanded.Fhat_x;
    outputs->Fhat_y = commanded.Fhat_y;
    return 0;
}

/* ---- the state ------------------------------------------------------------------------ */

size_t controllers_state_size(const Controllers *c) { return (size_t)c->state_size; }

int controllers_save(const Controllers *c, void *state, size_t size, char *message) {
    if (state == NULL || size != c->state_size) {
        return fail(message, "controllers_save: the state takes %lu bytes, %lu given",
                    (unsigned long)c->state_size, (unsigned long)size);
    }
    memcpy(state, c, (size_t)c->state_size);
    /* the memory given belongs to the instance, not to the state: a state is the same bytes
     * whichever instance saved it */
    memset((unsigned char *)state + offsetof(Controllers, memory_capacity), 0, sizeof(uint64_t));
    return 0;
}

/* A saved state, checked where it lies (it must be 8-byte aligned): one of this build's, its
 * config acceptable, and every offset, size, counter and index within what that config lays
 * out, so that stepping it reads and writes only its own memory. */
static int check_state(const void *state, size_t size, char *message) {
    const Controllers *h = state;
    const Estimator *e = NULL;
    size_t estimator_at = 0;
    Layout l;
    int32_t i, j;
    if (state == NULL || (uintptr_t)state % 8 != 0) {
        return fail(message, "state: the bytes must be 8-byte aligned");
    }
    if (size < sizeof(Controllers)) {
        return fail(message, "state: %lu bytes, shorter than a head of %lu", (unsigned long)size,
                    (unsigned long)sizeof(Controllers));
    }
    if (memcmp(h->magic, MAGIC, sizeof(MAGIC)) != 0) {
        return fail(message, "state: not a state of the C controllers (bad magic)");
    }
    if (h->format_version != FORMAT_VERSION || h->byte_order != BYTE_ORDER_MARK ||
        h->head_size != sizeof(Controllers)) {
        return fail(message,
                    "state: format %u, byte order %08x, head %u bytes; this build "
                    "reads format %u, byte order %08x, head %u bytes",
                    (unsigned)h->format_version, (unsigned)h->byte_order, (unsigned)h->head_size,
                    FORMAT_VERSION, BYTE_ORDER_MARK, (unsigned)sizeof(Controllers));
    }
    if (controllers_config_check(&h->config, message)) {
        return 1;
    }
    layout_of(&h->config, &l);
    if (h->state_size != l.state_end || h->memory_size != l.memory_end || size != l.state_end) {
        return fail(message, "state: %lu bytes, its config lays out %lu", (unsigned long)size,
                    (unsigned long)l.state_end);
    }
    if (h->sensor.report != l.report - offsetof(Controllers, sensor) ||
        h->sensor.report_capacity != l.report_capacity ||
        h->planner.path != l.planner_state - offsetof(Controllers, planner) ||
        h->planner.cumulative !=
            h->planner.path + round_up((size_t)l.planner.path_capacity * sizeof(Point)) ||
        h->planner.path_json !=
            h->planner.cumulative + round_up((size_t)l.planner.path_capacity * sizeof(double)) ||
        h->planner.work != l.work - offsetof(Controllers, planner) ||
        memcmp(&h->planner.settings.sizes, &l.planner, sizeof(l.planner)) != 0 ||
        h->tracker.kind != h->config.controller.kind) {
        return fail(message, "state: its buffers are not where its config puts them");
    }
    if (h->tracker.kind == CONTROLLERS_HEOL) {
        e = &h->tracker.heol.estimator;
        estimator_at = offsetof(Controllers, tracker.heol.estimator);
    } else if (h->tracker.kind == CONTROLLERS_MFPC) {
        e = &h->tracker.mfpc.estimator;
        estimator_at = offsetof(Controllers, tracker.mfpc.estimator);
    }
    if (e != NULL && (e->n != l.window_steps || e->rows != e->n + 1 || e->count < 0 ||
                      e->ring != l.estimator - estimator_at ||
                      e->weights != e->ring + 4 * (size_t)e->rows * sizeof(double))) {
        return fail(message, "state: the estimator does not match its config");
    }
    if (h->sensor.n_seen < 0 || h->sensor.n_seen > h->config.obstacle_count ||
        h->sensor.report_length >= h->sensor.report_capacity ||
        sensor_report(&h->sensor)[h->sensor.report_length] != '\0') {
        return fail(message, "state: the sensor saw %d obstacles of %d, or its text is cut",
                    (int)h->sensor.n_seen, (int)h->config.obstacle_count);
    }
    for (i = 0; i < h->sensor.n_seen; i++) {
        int32_t id = h->sensor.seen[i];
        if (id < 0 || id >= h->config.obstacle_count) {
            return fail(message, "state: the sensor saw obstacle %d of %d", (int)id,
                        (int)h->config.obstacle_count);
        }
        for (j = 0; j < i; j++) {
            if (h->sensor.seen[j] == id) {
                return fail(message, "state: the sensor saw obstacle %d twice", (int)id);
            }
        }
    }
    return planner_check(&h->planner, &h->config, h->sensor.n_seen, message);
}

int controllers_state_config(const void *state, size_t size, ControllersConfig *config,
                             char *message) {
    if (check_state(state, size, message)) {
        return 1;
    }
    *config = ((const Controllers *)state)->config;
    return 0;
}

int controllers_restore(Controllers *c, const void *state, size_t size, char *message) {
    uint64_t capacity = c->memory_capacity;
    if (check_state(state, size, message)) {
        return 1;
    }
    if (((const Controllers *)state)->memory_size > capacity) {
        return fail(message, "state: needs %lu bytes of instance memory, this instance has %lu",
                    (unsigned long)((const Controllers *)state)->memory_size,
                    (unsigned long)capacity);
    }
    memmove(c, state, size);
    c->memory_capacity = capacity;
    return 0;
}
