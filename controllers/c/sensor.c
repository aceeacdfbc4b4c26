/*
 * The obstacle sensor block (controllers/sensor.py): knows the world's obstacles and reports
 * those it has seen. An obstacle is detected once the distance from the MEASURED position to
 * its boundary falls to the sensing range; it stays detected. `detected` is the JSON list of
 * the detected obstacles, each with its index `id` in the world, in the order of detection,
 * written as json.dumps writes [{"id": i, **dataclasses.asdict(obstacle)}, ...].
 */
#include "internal.h"

#include <string.h>

/* An obstacle's entry: a circle at most 42 + 3 x 24 + 20 = 134 bytes ({"id": 15, "kind":
 * "circle", "center_m": [ and the rest, 24 being the longest repr of a double); a polygon
 * 45 + 4 for {"id": 15, "kind": "polygon", "vertices_m": [ and its end, then at most
 * 1 + 24 + 2 + 24 + 1 + 2 = 54 per vertex ([x, y], ). */
size_t sensor_report_capacity(const ControllersConfig *config) {
    size_t bytes = 8;
    int32_t i;
    for (i = 0; i < config->obstacle_count; i++) {
        bytes += 160 + 56 * (size_t)config->obstacle[i].vertex_count;
    }
    return bytes;
}

void sensor_init(Sensor *s, const ControllersConfig *config, char *report, size_t capacity) {
    memset(s, 0, sizeof(*s));
    s->sensing_range = config->avoidance.sensing_range_m;
    s->report = OFFSET(s, report);
    s->report_capacity = capacity;
    s->report_length = 2;
    memcpy(report, "[]", 3);
}

const char *sensor_report(const Sensor *s) { return AT_CONST(char, s, s->report); }

/* dataclasses.asdict of a Circle (kind, center_m, radius_m) or a Polygon (kind, vertices_m). */
static void write_obstacle(Text *text, int32_t id, const ControllersObstacle *o) {
    int32_t j;
    text_add(text, "{\"id\": ");
    text_int(text, (long)id);
    if (o->kind == CONTROLLERS_CIRCLE) {
        text_add(text, ", \"kind\": \"circle\", \"center_m\": [");
        text_float(text, o->center_x);
        text_add(text, ", ");
        text_float(text, o->center_y);
        text_add(text, "], \"radius_m\": ");
        text_float(text, o->radius);
    } else {
        text_add(text, ", \"kind\": \"polygon\", \"vertices_m\": [");
        for (j = 0; j < o->vertex_count; j++) {
            text_add(text, j == 0 ? "[" : ", [");
            text_float(text, o->vertex[j].x);
            text_add(text, ", ");
            text_float(text, o->vertex[j].y);
            text_add(text, "]");
        }
        text_add(text, "]");
    }
    text_add(text, "}");
}

static int write_report(Sensor *s, const ControllersConfig *config, char *message) {
    Text text;
    int32_t i;
    text_start(&text, AT(char, s, s->report), s->report_capacity);
    text_add(&text, "[");
    for (i = 0; i < s->n_seen; i++) {
        if (i > 0) {
            text_add(&text, ", ");
        }
        write_obstacle(&text, s->seen[i], &config->obstacle[s->seen[i]]);
    }
    text_add(&text, "]");
    if (text.overflow) {
        return fail(message, "sensor: the detected list does not fit its %lu bytes",
                    (unsigned long)s->report_capacity);
    }
    s->report_length = text.length;
    return 0;
}

static int is_seen(const Sensor *s, int32_t id) {
    int32_t i;
    for (i = 0; i < s->n_seen; i++) {
        if (s->seen[i] == id) {
            return 1;
        }
    }
    return 0;
}

/* The unseen obstacles within range of the position join the list, in index order. */
int sensor_step(Sensor *s, const ControllersConfig *config, Point position, char *message) {
    int32_t i, n_before = s->n_seen, newly[CONTROLLERS_MAX_OBSTACLES], n_newly = 0;
    if (s->n_seen == config->obstacle_count) {
        return 0;
    }
    for (i = 0; i < config->obstacle_count; i++) {
        if (!is_seen(s, i) &&
            obstacle_distance(&config->obstacle[i], position) <= s->sensing_range) {
            newly[n_newly++] = i;
        }
    }
    for (i = 0; i < n_newly; i++) {
        s->seen[s->n_seen++] = newly[i];
    }
    return s->n_seen != n_before ? write_report(s, config, message) : 0;
}
