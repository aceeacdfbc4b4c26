/*
 * Drives the C controllers (controllers/c/) for a run under AddressSanitizer and
 * UndefinedBehaviorSanitizer: closed loops with an exact Dubins plant past a circle and a
 * polygon (given clockwise) for HEOL, MFPC and pure pursuit, starts inside a danger zone,
 * save/restore within an instance and into a fresh one, damaged states, refused configs and
 * bad calls. The instance memory is malloc'ed to the exact size, so that a write past it is
 * caught. Exit code 0 and "ok" when every check holds.
 */
#include "controllers.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define CHECK(condition)                                                                           \
    do {                                                                                           \
        if (!(condition)) {                                                                        \
            fprintf(stderr, "check failed at line %d: %s\n", __LINE__, #condition);                \
            exit(1);                                                                               \
        }                                                                                          \
    } while (0)

#define STEPS 2001
#define TS 0.01

/* What a step gave, with the strings reduced to their length and a digest. */
typedef struct {
    double reals[15];
    int32_t mode, n_detected;
    size_t path_length, detected_length;
    unsigned long path_digest, detected_digest;
} Record;

static unsigned long digest(const char *s, size_t n) {
    unsigned long h = 1469598103u;
    size_t i;
    for (i = 0; i < n; i++) {
        h = (h ^ (unsigned char)s[i]) * 16777619u;
    }
    return h;
}

static void record(const ControllersOutputs *o, Record *r) {
    const double reals[15] = {o->x_ref,  o->y_ref,  o->vx_ref,   o->vy_ref, o->u1_ref,
                              o->u2_ref, o->tau,    o->obstacle, o->u1,     o->u2,
                              o->Fhat_x, o->Fhat_y, 0.0,         0.0,       0.0};
    memset(r, 0, sizeof(*r));
    memcpy(r->reals, reals, sizeof(reals));
    r->mode = o->mode;
    r->n_detected = o->n_detected;
    r->path_length = o->path_length;
    r->detected_length = o->detected_length;
    r->path_digest = digest(o->path, o->path_length);
    r->detected_digest = digest(o->detected, o->detected_length);
    CHECK(strlen(o->path) == o->path_length && strlen(o->detected) == o->detected_length);
}

static ControllersConfig paper_config(int32_t kind) {
    ControllersConfig config;
    controllers_config_defaults(&config);
    config.controller.kind = kind;
    if (kind == CONTROLLERS_MFPC) {
        config.controller.window_s = 0.3;
    }
    config.obstacle_count = 2;
    config.obstacle[0].kind = CONTROLLERS_CIRCLE;
    config.obstacle[0].center_x = 10.0;
    config.obstacle[0].center_y = 0.0;
    config.obstacle[0].radius = 1.0;
    config.obstacle[1].kind = CONTROLLERS_POLYGON; /* clockwise: init turns it round */
    config.obstacle[1].vertex_count = 4;
    config.obstacle[1].vertex[0].x = 13.5;
    config.obstacle[1].vertex[0].y = 2.0;
    config.obstacle[1].vertex[1].x = 13.5;
    config.obstacle[1].vertex[1].y = 3.0;
    config.obstacle[1].vertex[2].x = 14.5;
    config.obstacle[1].vertex[2].y = 3.0;
    config.obstacle[1].vertex[3].x = 14.5;
    config.obstacle[1].vertex[3].y = 2.0;
    return config;
}

static Controllers *make(const ControllersConfig *config, void **memory) {
    char message[CONTROLLERS_MESSAGE_LENGTH];
    size_t size = controllers_memory_size(config);
    Controllers *c;
    CHECK(size > 0);
    *memory = malloc(size);
    CHECK(*memory != NULL);
    c = controllers_init(*memory, size, config, message);
    if (c == NULL) {
        fprintf(stderr, "%s\n", message);
    }
    CHECK(c != NULL);
    return c;
}

/* Steps from..to-1 of the closed loop from the plant state (x, y), recording each step. */
static void run(Controllers *c, int from, int to, double *x, double *y, Record *records,
                int *modes_seen) {
    char message[CONTROLLERS_MESSAGE_LENGTH];
    ControllersOutputs o;
    int k, i;
    for (k = from; k < to; k++) {
        if (controllers_step(c, k, *x, *y, &o, message)) {
            fprintf(stderr, "step %d: %s\n", k, message);
            exit(1);
        }
        record(&o, &records[k]);
        for (i = 0; i < 12; i++) {
            CHECK(isfinite(records[k].reals[i]));
        }
        CHECK(o.mode >= 0 && o.mode <= 3);
        modes_seen[o.mode] = 1;
        *x += TS * o.u1 * cos(o.u2);
        *y += TS * o.u1 * sin(o.u2);
    }
}

static int same(const Record *a, const Record *b, int from, int to) {
    return memcmp(a + from, b + from, (size_t)(to - from) * sizeof(Record)) == 0;
}

static void closed_loop(int32_t kind, double x0, double y0) {
    static Record first[STEPS], again[STEPS], fresh[STEPS];
    char message[CONTROLLERS_MESSAGE_LENGTH];
    int modes[4] = {0, 0, 0, 0}, ignored[4];
    ControllersConfig config = paper_config(kind), restored_config;
    void *memory, *other_memory, *state;
    Controllers *c = make(&config, &memory), *other;
    double x = x0, y = y0, x_saved, y_saved;
    size_t size;
    const char *expected = "[{\"id\": 0, \"kind\": \"circle\", \"center_m\": [10.0, 0.0], "
                           "\"radius_m\": 1.0}, {\"id\": 1, \"kind\": \"polygon\", "
                           "\"vertices_m\": [[14.5, 2.0], [14.5, 3.0], [13.5, 3.0], [13.5, 2.0]]}]";
    ControllersOutputs o;
    run(c, 0, 700, &x, &y, first, modes);
    size = controllers_state_size(c);
    state = malloc(size);
    CHECK(state != NULL);
    CHECK(controllers_save(c, state, size, message) == 0);
    x_saved = x;
    y_saved = y;
    run(c, 700, STEPS, &x, &y, first, modes);
    CHECK(modes[CONTROLLERS_BYPASS_LEFT] || modes[CONTROLLERS_BYPASS_RIGHT]);
    CHECK(controllers_step(c, STEPS, x, y, &o, message) == 0);
    /* the circle is on the way; the polygon, above the descending stretch, is seen from the
     * bypass that passes the circle on the left (HEOL, pure pursuit) */
    CHECK(strncmp(o.detected, expected, 70) == 0);
    CHECK(kind == CONTROLLERS_MFPC || x0 != 0.0 ||
          (o.n_detected == 2 && strcmp(o.detected, expected) == 0));
    /* back to step 700 in the same instance */
    if (controllers_restore(c, state, size, message) != 0) {
        fprintf(stderr, "%s\n", message);
        exit(1);
    }
    x = x_saved;
    y = y_saved;
    run(c, 700, STEPS, &x, &y, again, ignored);
    CHECK(same(first, again, 700, STEPS));
    /* and in a fresh instance made from the state's own config */
    CHECK(controllers_state_config(state, size, &restored_config, message) == 0);
    other = make(&restored_config, &other_memory);
    CHECK(controllers_restore(other, state, size, message) == 0);
    x = x_saved;
    y = y_saved;
    run(other, 700, STEPS, &x, &y, fresh, ignored);
    CHECK(same(first, fresh, 700, STEPS));
    free(state);
    free(other_memory);
    free(memory);
}

/* A state damaged byte by byte is refused or restores into something that steps safely. */
static void damaged_states(void) {
    char message[CONTROLLERS_MESSAGE_LENGTH];
    static Record records[STEPS];
    int modes[4];
    ControllersConfig config = paper_config(CONTROLLERS_HEOL);
    void *memory, *scratch_memory;
    Controllers *c = make(&config, &memory), *scratch = make(&config, &scratch_memory);
    double x = 0.0, y = 0.0;
    size_t size = controllers_state_size(c), i;
    unsigned char *state = malloc(size), *copy = malloc(size);
    unsigned long seed = 12345;
    int trial, refused = 0;
    CHECK(state != NULL && copy != NULL);
    run(c, 0, 900, &x, &y, records, modes);
    CHECK(controllers_save(c, state, size, message) == 0);
    CHECK(controllers_save(c, state, size - 1, message) != 0);
    CHECK(controllers_restore(scratch, state, size - 8, message) != 0);
    memcpy(copy, state, size);
    copy[0] = 'X';
    CHECK(controllers_restore(scratch, copy, size, message) != 0 && strstr(message, "magic"));
    CHECK(controllers_restore(scratch, state + 1, size - 1, message) != 0); /* unaligned */
    for (trial = 0; trial < 300; trial++) {
        int flips = 1 + trial % 4, f;
        double px = x, py = y;
        /* anywhere, in the first 64 KiB (the head: counters, offsets, zones) or in the first
         * 12 KiB (the config, the sensor, the planner's settings) */
        size_t span = trial % 3 == 0 ? size : (trial % 3 == 1 ? 65536 : 12288);
        memcpy(copy, state, size);
        for (f = 0; f < flips; f++) {
            seed = seed * 6364136223846793005ul + 1442695040888963407ul;
            i = (size_t)(seed >> 33) % (span < size ? span : size);
            copy[i] = (unsigned char)(copy[i] ^ (1u << ((seed >> 20) & 7u)));
        }
        if (controllers_restore(scratch, copy, size, message) != 0) {
            refused++;
            continue;
        }
        for (f = 0; f < 20; f++) {
            ControllersOutputs o;
            if (controllers_step(scratch, 900 + f, px, py, &o, message) != 0) {
                break;
            }
            CHECK(strlen(o.path) == o.path_length && strlen(o.detected) == o.detected_length);
            if (isfinite(o.u1) && isfinite(o.u2) && fabs(o.u1) < 1e6) {
                px += TS * o.u1 * cos(o.u2);
                py += TS * o.u1 * sin(o.u2);
            }
        }
    }
    CHECK(refused > 0);
    printf("damaged states: %d of 300 refused, the others stepped\n", refused);
    free(state);
    free(copy);
    free(scratch_memory);
    free(memory);
}

static void refused(ControllersConfig config, const char *expected) {
    char message[CONTROLLERS_MESSAGE_LENGTH];
    double memory[64];
    CHECK(controllers_config_check(&config, message) != 0);
    if (strstr(message, expected) == NULL) {
        fprintf(stderr, "message '%s' lacks '%s'\n", message, expected);
        exit(1);
    }
    CHECK(controllers_memory_size(&config) == 0);
    CHECK(controllers_init(memory, sizeof(memory), &config, message) == NULL);
}

static void bad_configs_and_calls(void) {
    char message[CONTROLLERS_MESSAGE_LENGTH];
    ControllersConfig good = paper_config(CONTROLLERS_HEOL), config;
    ControllersOutputs o;
    void *memory;
    Controllers *c;
    size_t size = controllers_memory_size(&good);
    unsigned char *raw;
    config = good;
    config.obstacle_count = CONTROLLERS_MAX_OBSTACLES + 1;
    refused(config, "obstacle_count = 17");
    config = good;
    config.obstacle[1].vertex_count = CONTROLLERS_MAX_VERTICES + 1;
    refused(config, "obstacle[1].vertex_count = 33: more than the 32 vertices allowed");
    config = good;
    config.controller.window_s = -1.0;
    refused(config, "controller.window_s = -1.0: must be > 0");
    config = good;
    config.controller.gain_x_per_s = NAN;
    refused(config, "controller.gain_x_per_s: expected a finite number, got nan");
    config = good;
    config.controller.kind = CONTROLLERS_MFPC;
    config.controller.u2_limit_rad = 2.0;
    refused(config, "controller.u2_limit_rad = 2.0: must be < 1.5708");
    config = good;
    config.obstacle[1].vertex[2].x = 13.9; /* a dent */
    config.obstacle[1].vertex[2].y = 2.1;
    refused(config, "obstacle[1]: the polygon is not strictly convex");
    config = good;
    config.simulation.step_s = 1e-5;
    refused(config, "simulation.step_s = 1e-05");
    config = good;
    config.obstacle[0].radius = 0.0;
    refused(config, "obstacle[0].radius = 0.0: must be > 0");
    config = good;
    config.reference.kind = 7;
    refused(config, "reference.kind = 7");
    /* memory: too little, misaligned */
    raw = malloc(size + 8);
    CHECK(raw != NULL);
    CHECK(controllers_init(raw, size - 1, &good, message) == NULL && strstr(message, "needed"));
    CHECK(controllers_init(raw + 4, size, &good, message) == NULL && strstr(message, "aligned"));
    free(raw);
    /* steps refused */
    c = make(&good, &memory);
    CHECK(controllers_step(c, -1, 0.0, 0.0, &o, message) != 0 && strstr(message, "k = -1"));
    CHECK(controllers_step(c, 0, NAN, 0.0, &o, message) != 0 && strstr(message, "finite"));
    CHECK(controllers_step(c, 0, 0.0, 0.0, &o, message) == 0);
    free(memory);
}

int main(void) {
    closed_loop(CONTROLLERS_HEOL, 0.0, 0.0);
    closed_loop(CONTROLLERS_MFPC, 0.0, 0.0);
    closed_loop(CONTROLLERS_PURE_PURSUIT, 0.0, 0.0);
    closed_loop(CONTROLLERS_HEOL, 10.0, -1.3); /* in the circle's danger zone: it escapes */
    closed_loop(CONTROLLERS_MFPC, 9.0, -1.2);
    damaged_states();
    bad_configs_and_calls();
    printf("ok\n");
    return 0;
}
