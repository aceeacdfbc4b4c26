/*
 * The planner block (controllers/planner.py): reference + synchronisation + avoidance -> the
 * active reference, function for function.
 *
 * Modes: tracking (the original reference at r = t + tau); bypass_left / bypass_right (a taut
 * string round the danger zone of the obstacle(s) the reference crosses, or for MFPC a
 * heading-limited path, followed at constant speed); rejoin (the last tangent of the bypass,
 * and the junction that joins the car to a synchronised reference). A car that starts in a
 * danger zone, or is pushed deep into one while tracking, first leaves it. A car that is in a
 * zone or off its reference (an off-path start without synchronisation, a junction) when a
 * bypass is planned gets it from where it is, at once.
 *
 * Where the Python iterates its dicts of zones and obstacles (insertion order: the order the
 * sensor saw them), this iterates `known`; its sets are flags by obstacle id. Where the Python
 * would raise (an index out of range, a division by zero), the step fails with a message.
 */
#include "internal.h"

#include <math.h>
#include <string.h>

#define PATH_SLOPE_SHARE 0.6 /* cosim/loop/blocks.py: 0.6 x 0.5 x tan(1.45 rad) = 2.47 */

/* The planning work space, resolved from its offset for one step. */
typedef struct {
    Planner *p;
    const ControllersConfig *config;
    HullWork hull_work;
    Point *gathered, *hull, *reduced, *joined, *left, *right, *detour, *raw, *rest;
    double *hx, *hy, *bottom, *top, *ex, *ey, *zone, *ceiling, *envelope, *backward;
    char *message;
} Work;

/* A detour as the Python returns it: (path, side, r_a, r_b, starts now); path in w->detour. */
typedef struct {
    int n;
    int side;
    double r_a, r_b;
    int starts_now;
} Detour;

/* ---- sizes and memory ------------------------------------------------------------------ */

void planner_sizes(const ControllersConfig *config, PlannerSizes *sizes) {
    int32_t i, cluster = 4;
    int32_t horizon = (int32_t)HORIZON_SAMPLES(config->simulation.step_s);
    for (i = 0; i < config->obstacle_count; i++) {
        cluster += zone_point_bound(&config->obstacle[i]);
    }
    sizes->horizon_samples = horizon;
    sizes->cluster_capacity = cluster;
    /* the heading-limited path: a point per sample and the car's, after the escape's start;
     * the taut string: the escape's start and a chain round the hull of the zones and its ends */
    sizes->path_capacity = (horizon + 2 > cluster + 1 ? horizon + 2 : cluster + 1);
    sizes->unused = 0;
    /* a point [x,y], at most 1 + 24 + 1 + 24 + 1 bytes, and its comma */
    sizes->json_capacity = 8 + 56 * (uint64_t)sizes->path_capacity;
}

static size_t round_up(size_t bytes) { return (bytes + 15) / 16 * 16; }

size_t planner_state_bytes(const PlannerSizes *s) {
    size_t points = (size_t)s->path_capacity;
    return round_up(points * sizeof(Point)) + round_up(points * sizeof(double)) +
           round_up((size_t)s->json_capacity);
}

/* The work space's arrays, in order: see resolve_work. */
size_t planner_work_bytes(const PlannerSizes *s) {
    size_t c = (size_t)s->cluster_capacity, path = (size_t)s->path_capacity;
    size_t h = (size_t)s->horizon_samples + 1;
    return round_up(c * sizeof(OrderedPoint)) + 8 * round_up(c * sizeof(Point)) +
           round_up(path * sizeof(Point)) + round_up(h * sizeof(Point)) +
           round_up((path + 1) * sizeof(Point)) + 10 * round_up(h * sizeof(double));
}

static void *take(unsigned char **cursor, size_t bytes) {
    void *start = *cursor;
    *cursor += round_up(bytes);
    return start;
}

static void resolve_work(Work *w, Planner *p, const ControllersConfig *config, char *message) {
    unsigned char *cursor = AT(unsigned char, p, p->work);
    size_t c = (size_t)p->settings.sizes.cluster_capacity,
           path = (size_t)p->settings.sizes.path_capacity;
    size_t h = (size_t)p->settings.sizes.horizon_samples + 1;
    w->p = p;
    w->config = config;
    w->message = message;
    w->hull_work.capacity = (int)c;
    w->hull_work.sorted = take(&cursor, c * sizeof(OrderedPoint));
    w->hull_work.lower = take(&cursor, c * sizeof(Point));
    w->hull_work.upper = take(&cursor, c * sizeof(Point));
    w->gathered = take(&cursor, c * sizeof(Point));
    w->hull = take(&cursor, c * sizeof(Point));
    w->reduced = take(&cursor, c * sizeof(Point));
    w->joined = take(&cursor, c * sizeof(Point));
    w->left = take(&cursor, c * sizeof(Point));
    w->right = take(&cursor, c * sizeof(Point));
    w->detour = take(&cursor, path * sizeof(Point));
    w->raw = take(&cursor, h * sizeof(Point));
    w->rest = take(&cursor, (path + 1) * sizeof(Point));
    w->hx = take(&cursor, h * sizeof(double));
    w->hy = take(&cursor, h * sizeof(double));
    w->bottom = take(&cursor, h * sizeof(double));
    w->top = take(&cursor, h * sizeof(double));
    w->ex = take(&cursor, h * sizeof(double));
    w->ey = take(&cursor, h * sizeof(double));
    w->zone = take(&cursor, h * sizeof(double));
    w->ceiling = take(&cursor, h * sizeof(double));
    w->envelope = take(&cursor, h * sizeof(double));
    w->backward = take(&cursor, h * sizeof(double));
}

static Point *bypass_path(Planner *p) { return AT(Point, p, p->path); }
static double *bypass_cumulative(Planner *p) { return AT(double, p, p->cumulative); }

void planner_settings(const ControllersConfig *config, PlannerSettings *s) {
    const ControllersController *c = &config->controller;
    memset(s, 0, sizeof(*s));
    s->reference = config->reference;
    s->ts = config->simulation.step_s;
    s->margin = config->avoidance.margin_m;
    s->lead = config->avoidance.lead_m;
    s->horizon = HORIZON_S;
    /* cosim/loop/blocks.py: MFPC passes on the right, with a heading limit (mfpc_path_heading) */
    s->side = c->kind == CONTROLLERS_MFPC ? SIDE_RIGHT : SIDE_SHORTER;
    s->has_heading_limit = c->kind == CONTROLLERS_MFPC;
    s->heading_limit =
        s->has_heading_limit ? atan(PATH_SLOPE_SHARE * 0.5 * tan(c->u2_limit_rad)) : 0.0;
    s->sync_enabled = config->synchronisation.enabled;
    s->sync_threshold = config->synchronisation.threshold_m;
    s->sync_window = config->synchronisation.window_s;
    planner_sizes(config, &s->sizes);
}

void planner_init(Planner *p, const ControllersConfig *config, unsigned char *state,
                  unsigned char *work) {
    memset(p, 0, sizeof(*p));
    planner_settings(config, &p->settings);
    p->tau = 0.0;
    p->path = OFFSET(p, state);
    p->cumulative = p->path + round_up((size_t)p->settings.sizes.path_capacity * sizeof(Point));
    p->path_json =
        p->cumulative + round_up((size_t)p->settings.sizes.path_capacity * sizeof(double));
    p->work = OFFSET(p, work);
    memcpy(AT(char, p, p->path_json), "[]", 3);
}

const char *planner_path(const Planner *p) {
    return p->has_bypass ? AT_CONST(char, p, p->path_json) : "[]";
}

size_t planner_path_length(const Planner *p) {
    return p->has_bypass ? (size_t)p->bypass.json_length : 2;
}

/* ---- the reference ------------------------------------------------------------------- */

static Point position_at(const Planner *p, double r) {
    Point out;
    double vx, vy;
    reference_at(&p->settings.reference, r, &out.x, &out.y, &vx, &vy);
    return out;
}

static double speed_at(const Planner *p, double r) {
    double x, y, vx, vy;
    reference_at(&p->settings.reference, r, &x, &y, &vx, &vy);
    return sqrt(vx * vx + vy * vy);
}

static double distance_between(Point a, Point b) {
    double dx = a.x - b.x, dy = a.y - b.y;
    return sqrt(dx * dx + dy * dy);
}

/* ---- synchronisation --------------------------------------------------------------------- */

/* Shift the reference to the nearest point ahead (section 5), and join the car to it: the
 * junction adds to the shifted reference an offset that starts at the car and fades with the
 * smoothstep sigma(s) = 3 s^2 - 2 s^3 over T_j = 1.5 |offset| / |v_ref|. */
static int synchronise_reference(Planner *p, double t, Point position, double r_low, double r_high,
                                 char *message) {
    double x, y, vx, vy, distance, duration, r_star;
    if (synchronise(&p->settings.reference, position, r_low, r_high, p->settings.ts, &r_star,
                    message)) {
        return 1;
    }
    p->tau = r_star - t;
    reference_at(&p->settings.reference, t + p->tau, &x, &y, &vx, &vy);
    p->junction.offset_x = position.x - x;
    p->junction.offset_y = position.y - y;
    distance = sqrt(p->junction.offset_x * p->junction.offset_x +
                    p->junction.offset_y * p->junction.offset_y);
    duration = 1.5 * distance / py_max(sqrt(vx * vx + vy * vy), 1e-6);
    p->has_junction = duration > p->settings.ts;
    p->junction.start_t = t;
    p->junction.duration = duration;
    return 0;
}

/* The original reference at t + tau, plus the fading junction offset; whether it is joining:
 *
 *     fade = 1 - s^2 (3 - 2 s),   rate = -6 s (1 - s) / T_j,   s = (t - t_j) / T_j. */
static int active_reference(Planner *p, double t, double *x, double *y, double *vx, double *vy) {
    double s, fade, rate;
    reference_at(&p->settings.reference, t + p->tau, x, y, vx, vy);
    if (!p->has_junction) {
        return 0;
    }
    s = (t - p->junction.start_t) / p->junction.duration;
    if (s >= 1.0) {
        p->has_junction = 0;
        return 0;
    }
    fade = 1.0 - s * s * (3.0 - 2.0 * s);
    rate = -6.0 * s * (1.0 - s) / p->junction.duration;
    *x = *x + fade * p->junction.offset_x;
    *y = *y + fade * p->junction.offset_y;
    *vx = *vx + rate * p->junction.offset_x;
    *vy = *vy + rate * p->junction.offset_y;
    return 1;
}

/* ---- avoidance: what the reference meets ---------------------------------------------------- */

/* Take in the obstacles the sensor reports (those after the ones known): their danger zones.
 * Whether there is a new one, or -1 on failure. */
static int learn(Work *w, const Sensor *sensor) {
    Planner *p = w->p;
    int new_one = 0;
    while (p->n_known < sensor->n_seen) {
        int32_t id = sensor->seen[p->n_known];
        Zone *zone = &p->zones[id];
        zone->count = zone_polygon(&w->config->obstacle[id], p->settings.margin, zone->points,
                                   ZONE_CAPACITY, &w->hull_work);
        if (zone->count < 0) {
            return -fail(w->message, "planner: the danger zone of obstacle %d has too many points",
                         (int)id);
        }
        p->known[p->n_known++] = id;
        new_one = 1;
    }
    return new_one;
}

/* Whether q is inside the convex CCW polygon (or on its boundary): on the left of every edge. */
static int point_inside(Point q, const Point *polygon, int n) {
    int i;
    for (i = 0; i < n; i++) {
        Point a = polygon[i], b = polygon[(i + 1) % n];
        if (!((b.x - a.x) * (q.y - a.y) - (b.y - a.y) * (q.x - a.x) >= 0.0)) {
            return 0;
        }
    }
    return 1;
}

/* The first reference time inside the polygon ahead (on the grid r_now + Ts i over the
 * horizon) and the last before it leaves it again; 0 when the reference does not enter it. */
static int crossing(const Planner *p, const Point *polygon, int n, double r_now, double *entry,
                    double *exit_) {
    int32_t i, first = -1, last;
    int32_t samples = p->settings.sizes.horizon_samples;
    for (i = 0; i < samples; i++) {
        if (point_inside(
                reference_position(&p->settings.reference, r_now + p->settings.ts * (double)i),
                polygon, n)) {
            first = i;
            break;
        }
    }
    if (first < 0) {
        return 0;
    }
    last = samples - 1;
    for (i = first + 1; i < samples; i++) {
        if (!point_inside(
                reference_position(&p->settings.reference, r_now + p->settings.ts * (double)i),
                polygon, n)) {
            last = i - 1;
            break;
        }
    }
    *entry = r_now + p->settings.ts * (double)first;
    *exit_ = r_now + p->settings.ts * (double)last;
    return 1;
}

/* The length of the reference from r_a to r_b: the polyline through n = max(2, round((r_b -
 * r_a) / Ts) + 1) evenly spaced times r_i = r_a + i (r_b - r_a) / (n - 1), the last r_b,
 * summed in order. */
static int reference_length(const Planner *p, double r_a, double r_b, double *length,
                            char *message) {
    double samples = py_max(2.0, py_round((r_b - r_a) / p->settings.ts) + 1.0);
    int64_t n, i;
    double step, total = 0.0;
    Point previous;
    if (!(samples <= SYNCHRONISE_MAX_SAMPLES)) {
        return fail(message, "planner: the reference from %g to %g s has more than %g samples", r_a,
                    r_b, SYNCHRONISE_MAX_SAMPLES);
    }
    n = (int64_t)samples;
    step = (r_b - r_a) / (double)(n - 1);
    previous = reference_position(&p->settings.reference, r_a + step * 0.0);
    for (i = 1; i < n; i++) {
        double r = i == n - 1 ? r_b : r_a + step * (double)i;
        Point q = reference_position(&p->settings.reference, r);
        double dx = q.x - previous.x, dy = q.y - previous.y;
        double piece = sqrt(dx * dx + dy * dy);
        total = i == 1 ? piece : total + piece;
        previous = q;
    }
    *length = total;
    return 0;
}

/* The convex hull of the zones of the obstacles in `cluster`, into `hull`; its size or -1. */
static int cluster_hull(Work *w, const uint8_t *cluster, Point *hull) {
    Planner *p = w->p;
    int32_t k;
    int n = 0, j;
    for (k = 0; k < p->n_known; k++) {
        const Zone *zone = &p->zones[p->known[k]];
        if (!cluster[p->known[k]]) {
            continue;
        }
        for (j = 0; j < zone->count; j++) {
            w->gathered[n++] = zone->points[j];
        }
    }
    return convex_hull(w->gathered, n, hull, &w->hull_work);
}

/* ---- the detours -------------------------------------------------------------------------- */

/* The cluster's obstacle nearest to p: the first of the least distance, ids in order. */
static const ControllersObstacle *nearest(const Work *w, Point q, const uint8_t *cluster) {
    int32_t id, best = -1;
    double best_distance = 0.0;
    for (id = 0; id < CONTROLLERS_MAX_OBSTACLES; id++) {
        double distance;
        if (!cluster[id]) {
            continue;
        }
        distance = obstacle_distance(&w->config->obstacle[id], q);
        if (best < 0 || distance < best_distance) {
            best = id;
            best_distance = distance;
        }
    }
    return &w->config->obstacle[best]; /* the cluster holds `first` at least */
}

/* The taut string (tangent - boundary - tangent) round the hull, from a point `lead` before it
 * on the reference (or from the car, when that point is passed or in the zone, or when
 * from_car; or from start_point) to a point `lead` after it; the shorter side, or the
 * planner's. A car inside the zone first leaves it straight away from the obstacle
 * (away_from), to 2 cm beyond the zone's boundary (ray_exit). */
static int taut_detour(Work *w, double r_now, double entry, double exit_, Point position,
                       const Point *start_point, const uint8_t *cluster, const Point *hull,
                       int n_hull, int from_car, Detour *d) {
    Planner *p = w->p;
    double r_a =
        py_max(r_now, entry - py_max(p->settings.lead / speed_at(p, entry), p->settings.ts));
    double r_b = exit_ + py_max(p->settings.lead / speed_at(p, exit_), p->settings.ts);
    Point a = start_point != NULL ? *start_point : position_at(p, r_a), b;
    int a_is_position = 0, escape = 0, count = 0, i, side;
    if (from_car || polygon_distance(a, hull, n_hull) <= 0.0 ||
        polygon_distance(position, hull, n_hull) < 0.0) {
        a = position; /* off its way, seen too late, or in the zone: leave from the car */
        a_is_position = 1;
    }
    if (polygon_distance(a, hull, n_hull) <= 0.0) {
        w->detour[count++] = a;
        a = ray_exit(a, away_from(nearest(w, a, cluster), a), hull, n_hull, 0.02);
        escape = 1;
        a_is_position = 0;
    }
    b = position_at(p, r_b);
    if (segment_crosses(a, b, hull, n_hull)) {
        int n_left, n_right;
        const Point *chain;
        int n_chain;
        if (bypass_chains(a, b, hull, n_hull, w->joined, &w->hull_work, w->left, &n_left, w->right,
                          &n_right, w->message)) {
            return 1;
        }
        side = p->settings.side != SIDE_SHORTER ? p->settings.side
               : polyline_length(w->left, n_left) <= polyline_length(w->right, n_right)
                   ? SIDE_LEFT
                   : SIDE_RIGHT;
        chain = side == SIDE_LEFT ? w->left : w->right;
        n_chain = side == SIDE_LEFT ? n_left : n_right;
        for (i = 0; i < n_chain; i++) {
            w->detour[count++] = chain[i];
        }
    } else {
        w->detour[count++] = a;
        w->detour[count++] = b;
        side = p->settings.side != SIDE_SHORTER ? p->settings.side : SIDE_RIGHT;
    }
    d->n = count;
    d->side = side;
    d->r_a = r_a;
    d->r_b = r_b;
    d->starts_now = escape || a_is_position || start_point != NULL;
    return 0;
}

/* The reference time of element j of the envelope's arrays: the horizon's times r_now + Ts i,
 * or, from the car, times[0] then the times from first_ahead on. */
static double array_time(const Planner *p, double r_now, int from_car, int32_t first_ahead,
                         int32_t j) {
    int32_t i = !from_car ? j : (j == 0 ? 0 : first_ahead + j - 1);
    return r_now + p->settings.ts * (double)i;
}

/* The Lipschitz envelope below (right) or above (left) the zone, from the reference point at
 * r_now or from the car (any point off the reference: see limited_detour): the arrays x, y,
 * ceiling, zone start with the car's position when there is one, then the reference ahead of
 * it. From the car, with E the envelope of the ceiling c and x_0 the car's x, the path is
 *
 *     P(x) = max( E(x), c(x_0) - s (x - x_0) ),
 *
 * which must not enter the zone (P <= the zone's bound). It ends where it is back on the
 * reference after the zone, or, from the car when the reference ahead does not enter the
 * zone, where it first meets it. The path goes into w->detour from index `prefix` on; `found`
 * says whether it works. */
static int envelope(Work *w, double r_now, int side, double slope, const Point *car, int prefix,
                    Detour *d, int *found) {
    Planner *p = w->p;
    int32_t samples = p->settings.sizes.horizon_samples, first_ahead = 0, n, j, inside0 = -1,
            end0 = -1;
    int32_t first, last, after, k;
    double sign = side == SIDE_RIGHT ? 1.0 : -1.0; /* the left side is the right with y -> -y */
    double *x = w->ex, *y = w->ey, *ceiling = w->ceiling, *env = w->envelope, *zone = w->zone;
    *found = 0;
    if (car != NULL) {
        while (first_ahead < samples && !(w->hx[first_ahead] > car->x + 1e-9)) {
            first_ahead++;
        }
        if (first_ahead == samples) {
            return 0;
        }
        x[0] = car->x;
        y[0] = car->y;
        zone[0] = INFINITY;
        ceiling[0] = sign * car->y;
        n = 1;
    } else {
        n = 0;
    }
    for (j = first_ahead; j < samples; j++, n++) {
        /* the zone's bound: +inf where the vertical misses the zone */
        double bound = sign > 0 ? w->bottom[j] : -w->top[j];
        x[n] = w->hx[j];
        y[n] = w->hy[j];
        zone[n] = bound;
        ceiling[n] = np_minimum(sign * w->hy[j], bound);
    }
    lipschitz_below(x, ceiling, n, slope, env, w->backward);
    if (car == NULL && env[0] < ceiling[0] - 1e-9) {
        return 0; /* cannot leave the reference here with the slope allowed */
    }
    if (car != NULL) {
        for (j = 0; j < n; j++) {
            env[j] = np_maximum(env[j], ceiling[0] - slope * (x[j] - x[0]));
        }
        for (j = 0; j < n; j++) {
            if (env[j] > zone[j] + 1e-9) {
                return 0; /* the way from the car enters the zone with the slope allowed */
            }
        }
    }
#define OFF(i) (fabs(env[i] - sign * y[i]) > 1e-6) /* where the path is not on the reference */
    for (j = 0; j < n; j++) {
        if (ceiling[j] < sign * y[j]) { /* where the reference is in the zone */
            inside0 = j;
            break;
        }
    }
    if (car == NULL && (inside0 < 0 || OFF(0))) {
        return 0;
    }
    after = inside0 >= 0 ? inside0 : 1; /* from the car, the car's own point is not a rejoin */
    for (j = after; j < n; j++) {
        if (!OFF(j)) {
            end0 = j;
            break;
        }
    }
    if (end0 < 0) {
        return 0; /* no rejoin within the horizon */
    }
    if (car != NULL) {
        first = 0;
    } else {
        first = -1;
        for (j = 0; j <= inside0; j++) {
            if (OFF(j)) {
                first = j;
                break;
            }
        }
        if (first < 0) {
            return 0; /* the reference grazes the zone, by less than the tolerance of OFF */
        }
        first = first - 1 > 0 ? first - 1 : 0;
    }
#undef OFF
    last = end0;
    for (k = first; k <= last; k++) {
        w->raw[k - first].x = x[k];
        w->raw[k - first].y = sign * env[k];
    }
    d->n = prefix + collinear_free(w->raw, last - first + 1, w->detour + prefix);
    d->side = side;
    d->r_a = array_time(p, r_now, car != NULL, first_ahead, first);
    d->r_b = array_time(p, r_now, car != NULL, first_ahead, last);
    d->starts_now = car != NULL;
    *found = 1;
    return 0;
}

/* Where a car in a zone goes first with a tracker that only moves forward, to 2 cm beyond the
 * zone's boundary (ray_exit): straight away from the obstacle (n = away_from) when n_x >= 0;
 * else straight up or down: the way whose drifting version, tilted forward to the heading
 * limit h (direction (cos h, +-sin h)), runs farther before it meets the obstacle (from 1 mm
 * out of it along n if the position is inside it); if both run as far (within 1 mm), or miss
 * it, the shorter way out of the zone. */
static int forward_escape(Work *w, Point position, const uint8_t *cluster, const Point *zone,
                          int n_zone, Point *out) {
    const ControllersObstacle *obstacle = nearest(w, position, cluster);
    Point n = away_from(obstacle, position), body[ZONE_CAPACITY], probe, straight = {0.0, 0.0};
    double h = w->p->settings.heading_limit, run[2], out_of_zone[2], s_in, s_out, way;
    int n_body, k;
    if (n.x >= 0.0) {
        *out = ray_exit(position, n, zone, n_zone, 0.02);
        return 0;
    }
    /* the obstacle itself, as a convex polygon containing it */
    n_body = zone_polygon(obstacle, 0.0, body, ZONE_CAPACITY, &w->hull_work);
    if (n_body < 0) {
        return fail(w->message, "planner: an obstacle's polygon has too many points");
    }
    probe = obstacle_distance(obstacle, position) > 0.0
                ? position
                : ray_exit(position, n, body, n_body, 0.001);
    for (k = 0; k < 2; k++) { /* way = 1, then -1 */
        Point tilted, vertical;
        way = k == 0 ? 1.0 : -1.0;
        tilted.x = cos(h);
        tilted.y = way * sin(h);
        vertical.x = 0.0;
        vertical.y = way;
        ray_span(probe, tilted, body, n_body, &s_in, &s_out);
        run[k] = s_in <= s_out ? s_in : (double)INFINITY;
        ray_span(position, vertical, zone, n_zone, &s_in, &s_out);
        out_of_zone[k] = s_out;
    }
    if (run[0] == run[1] || fabs(run[0] - run[1]) <= 0.001) { /* both miss it, or as far */
        way = out_of_zone[0] < out_of_zone[1] ? 1.0 : -1.0;
    } else {
        way = run[0] > run[1] ? 1.0 : -1.0;
    }
    straight.y = way;
    *out = ray_exit(position, straight, zone, n_zone, 0.02);
    return 0;
}

/* A detour whose heading stays within +-heading_limit, for a tracker that cannot turn further
 * (MFPC, which also needs x to increase). With s = tan(heading_limit), passing the zone on the
 * right of travel (+x: below) means y <= bottom(x) of the zone, and y <= y_ref(x) elsewhere;
 * the highest such path is the Lipschitz envelope
 *
 *     y(x) = min over x' of ( c(x') + s |x - x'| ),   c = min(y_ref, bottom of the zone),
 *
 * (on the left, the same above the zone, mirrored). It starts from the reference point at
 * r_now, or from the car when the envelope must leave at once, or always from the car when
 * from_car. A car in the zone first leaves it (forward_escape); the envelope starts where it
 * has left, the car's position first on the path. The tries, in order, until one works: the
 * planner's side with half the steepest slope, then the steepest; the other side likewise;
 * then the same with a margin of 0.8, 0.6, 0.5, ... 0.1 of the full one. `found` 0 when no
 * try works (the taut string is then used). full: the cluster's hull at the full margin. */
static int limited_detour(Work *w, double r_now, Point position, const uint8_t *cluster,
                          const Point *full, int n_full, int from_car, Detour *d, int *found) {
    static const double fractions[] = {1.0, 0.8, 0.6, 0.5, 0.4, 0.3, 0.2, 0.1};
    Planner *p = w->p;
    int32_t samples = p->settings.sizes.horizon_samples, i;
    double steepest, slopes[2];
    int escape = 0, preferred, sides[2], f, s, l, c;
    Point car = position;
    *found = 0;
    for (i = 0; i < samples; i++) {
        Point q = reference_position(&p->settings.reference, r_now + p->settings.ts * (double)i);
        w->hx[i] = q.x;
        w->hy[i] = q.y;
    }
    for (i = 0; i + 1 < samples; i++) {
        if (!(w->hx[i + 1] - w->hx[i] > 0.0)) {
            return 0;
        }
    }
    steepest = tan(p->settings.heading_limit);
    slopes[0] = 0.5 * steepest;
    slopes[1] = steepest;
    if (polygon_distance(position, full, n_full) < 0.0) { /* in the zone: out of it first */
        if (forward_escape(w, position, cluster, full, n_full, &car)) {
            return 1;
        }
        escape = 1;
        w->detour[0] = position;
    }
    preferred = p->settings.side == SIDE_LEFT ? SIDE_LEFT : SIDE_RIGHT;
    sides[0] = preferred;
    sides[1] = preferred == SIDE_LEFT ? SIDE_RIGHT : SIDE_LEFT;
    for (f = 0; f < 8; f++) {
        const Point *hull = full;
        int n_hull = n_full;
        if (fractions[f] != 1.0) {
            int32_t k;
            int n = 0;
            for (k = 0; k < p->n_known; k++) {
                int32_t id = p->known[k];
                int count;
                if (!cluster[id]) {
                    continue;
                }
                count = zone_polygon(&w->config->obstacle[id], fractions[f] * p->settings.margin,
                                     w->gathered + n, ZONE_CAPACITY, &w->hull_work);
                if (count < 0) {
                    return fail(w->message, "planner: a reduced danger zone has too many points");
                }
                n += count;
            }
            n_hull = convex_hull(w->gathered, n, w->reduced, &w->hull_work);
            hull = w->reduced;
        }
        vertical_extent(hull, n_hull, w->hx, samples, w->bottom, w->top);
        for (s = 0; s < 2; s++) {
            for (l = 0; l < 2; l++) {
                /* the starts: the reference point, then the car; only the car if it has left a
                 * zone or from_car */
                for (c = escape || from_car ? 1 : 0; c < 2; c++) {
                    if (envelope(w, r_now, sides[s], slopes[l], c == 0 ? NULL : &car, escape, d,
                                 found)) {
                        return 1;
                    }
                    if (*found) {
                        return 0;
                    }
                }
            }
        }
    }
    return 0;
}

/* ---- planning -------------------------------------------------------------------------- */

static int write_path_json(Planner *p, char *message) {
    Text text;
    const Point *path = bypass_path(p);
    int32_t i;
    text_start(&text, AT(char, p, p->path_json), (size_t)p->settings.sizes.json_capacity);
    text_add(&text, "[");
    for (i = 0; i < p->bypass.n_points; i++) {
        text_add(&text, i == 0 ? "[" : ",[");
        text_float(&text, py_round3(path[i].x));
        text_add(&text, ",");
        text_float(&text, py_round3(path[i].y));
        text_add(&text, "]");
    }
    text_add(&text, "]");
    if (text.overflow) {
        return fail(message, "planner: the path's JSON does not fit its buffer");
    }
    p->bypass.json_length = text.length;
    return 0;
}

/* Plan a bypass of the first detected zone that the reference crosses ahead of r_from (default:
 * the current reference time), or that holds the car. Zones that the detour would cross join
 * the bypassed cluster, and the detour goes round the convex hull of the cluster. When it is
 * replanned during a bypass it starts at start_point, the current active reference point.
 * Otherwise it starts from the car (from_car) when the car is farther than the
 * synchronisation threshold from the reference point at r_now: |position - p_ref(r_now)| >
 * threshold; during a junction, "the car" is the junction's current point. */
static int plan(Work *w, double t, Point position, int has_r_from, double r_from,
                const Point *start_point) {
    Planner *p = w->p;
    double r_now = has_r_from ? r_from : t + p->tau, best_time = 0.0, length = 0.0, speed;
    int32_t k, best_id = -1, first, pass;
    uint8_t cluster[CONTROLLERS_MAX_OBSTACLES];
    Detour d = {0, SIDE_RIGHT, 0.0, 0.0, 0};
    double *cumulative;
    Point *path, now = position_at(p, r_now);
    int n_hull, i, from_car;
    from_car = start_point == NULL && distance_between(position, now) > p->settings.sync_threshold;
    if (from_car) {
        double x_j, y_j, vx_j, vy_j;
        if (active_reference(p, t, &x_j, &y_j, &vx_j, &vy_j)) {
            position.x = x_j;
            position.y = y_j;
        }
    }
    for (k = 0; k < p->n_known; k++) {
        int32_t id = p->known[k];
        const Zone *zone = &p->zones[id];
        double entry, exit_, time;
        if (p->handled[id]) {
            continue;
        }
        if (crossing(p, zone->points, zone->count, r_now, &entry, &exit_)) {
            time = entry;
        } else if (polygon_distance(position, zone->points, zone->count) < 0.0) {
            time = r_now; /* the car is in the zone: it leaves it first */
        } else {
            p->handled[id] = 1; /* not on the way (a detour that meets it goes round it) */
            continue;
        }
        if (best_id < 0 || time < best_time || (time == best_time && id < best_id)) {
            best_time = time;
            best_id = id;
        }
    }
    if (best_id < 0) {
        p->has_bypass = 0;
        return 0;
    }
    first = best_id;
    memset(cluster, 0, sizeof(cluster));
    cluster[first] = 1;
    for (pass = 0; pass < p->n_known; pass++) {
        double entry, exit_;
        int found = 0, crossed = 0;
        n_hull = cluster_hull(w, cluster, w->hull);
        if (n_hull < 0) {
            return fail(w->message, "planner: the bypassed zones have too many points");
        }
        if (!crossing(p, w->hull, n_hull, r_now, &entry, &exit_)) {
            entry = r_now;
            exit_ = r_now;
        }
        if (p->settings.has_heading_limit && start_point == NULL) {
            if (limited_detour(w, r_now, position, cluster, w->hull, n_hull, from_car, &d,
                               &found)) {
                return 1;
            }
        }
        if (!found && taut_detour(w, r_now, entry, exit_, position, start_point, cluster, w->hull,
                                  n_hull, from_car, &d)) {
            return 1;
        }
        for (k = 0; k < p->n_known; k++) {
            int32_t id = p->known[k];
            const Zone *zone = &p->zones[id];
            if (cluster[id]) {
                continue;
            }
            for (i = 0; i + 1 < d.n; i++) {
                if (segment_crosses(w->detour[i], w->detour[i + 1], zone->points, zone->count)) {
                    cluster[id] = 2; /* crossed: joins the cluster after this pass */
                    crossed = 1;
                    break;
                }
            }
        }
        if (!crossed) {
            break;
        }
        for (k = 0; k < CONTROLLERS_MAX_OBSTACLES; k++) {
            cluster[k] = cluster[k] != 0;
        }
    }
    if (d.n < 2) {
        return fail(w->message, "planner: a bypass of %d point", d.n);
    }
    path = bypass_path(p);
    cumulative = bypass_cumulative(p);
    for (i = 0; i < d.n; i++) {
        path[i] = w->detour[i];
    }
    cumulative_lengths(path, d.n, cumulative);
    /* the mean speed of the reference stretch replaced (its speed at r_a if none) */
    if (d.r_b > d.r_a) {
        if (reference_length(p, d.r_a, d.r_b, &length, w->message)) {
            return 1;
        }
        speed = length / (d.r_b - d.r_a);
    } else {
        speed = speed_at(p, d.r_a);
    }
    for (k = 0; k < CONTROLLERS_MAX_OBSTACLES; k++) {
        if (cluster[k]) {
            p->handled[k] = 1;
        }
    }
    p->has_bypass = 1;
    p->bypass.n_points = d.n;
    p->bypass.rejoin_s = cumulative[d.n - 2];
    p->bypass.speed = speed;
    p->bypass.r_start = d.r_a;
    p->bypass.r_low = start_point != NULL ? r_now : d.r_a;
    p->bypass.t_b = d.r_b;
    p->bypass.side = d.side;
    p->bypass.obstacle = first;
    p->bypass.started = d.starts_now;
    p->bypass.started_t = d.starts_now ? t : 0.0;
    return write_path_json(p, w->message);
}

/* Whether the car, while tracking, is deep in a danger zone (closer to an obstacle than half
 * the margin, so that noise on a zone's edge does not count): that obstacle is no longer
 * handled. */
static int pushed_in(Planner *p, const ControllersConfig *config, Point position) {
    int32_t k;
    int pushed = 0;
    for (k = 0; k < p->n_known; k++) {
        int32_t id = p->known[k];
        if (obstacle_distance(&config->obstacle[id], position) < 0.5 * p->settings.margin) {
            p->handled[id] = 0;
            pushed = 1;
        }
    }
    return pushed;
}

/* New obstacles: plan, or replan the pending or current bypass if they are in its way. */
static int replan(Work *w, double t, Point position) {
    Planner *p = w->p;
    const Point *path = bypass_path(p);
    const double *cumulative = bypass_cumulative(p);
    Point here, tangent;
    double s;
    int32_t k;
    int n_rest = 0, i;
    if (!p->has_bypass) {
        return plan(w, t, position, 0, 0.0, NULL);
    }
    if (!p->bypass.started) {
        p->handled[p->bypass.obstacle] = 0;
        return plan(w, t, position, 0, 0.0, NULL);
    }
    s = p->bypass.speed * (t - p->bypass.started_t);
    point_at(path, cumulative, p->bypass.n_points, s, &here, &tangent);
    w->rest[n_rest++] = here;
    for (i = 0; i < p->bypass.n_points; i++) {
        if (cumulative[i] > s) {
            w->rest[n_rest++] = path[i];
        }
    }
    for (k = 0; k < p->n_known; k++) {
        int32_t id = p->known[k];
        const Zone *zone = &p->zones[id];
        if (p->handled[id]) {
            continue;
        }
        for (i = 0; i + 1 < n_rest; i++) {
            if (segment_crosses(w->rest[i], w->rest[i + 1], zone->points, zone->count)) {
                return plan(w, t, position, 1, p->bypass.r_low, &here);
            }
        }
    }
    return 0;
}

/* End of a bypass: back on the reference at B, resynchronised if the car is far from B (a
 * junction in progress when the bypass started is over: the bypass replaced it). */
static int finish(Work *w, double t, Point position) {
    Planner *p = w->p;
    Point b = bypass_path(p)[p->bypass.n_points - 1];
    double t_b = p->bypass.t_b, r_low = p->bypass.r_low;
    p->has_bypass = 0;
    p->has_junction = 0;
    p->tau = t_b - t;
    if (distance_between(position, b) > p->settings.sync_threshold &&
        synchronise_reference(p, t, position, r_low, t_b + p->settings.sync_window, w->message)) {
        return 1;
    }
    return plan(w, t, position, 0, 0.0, NULL);
}

/* ---- the block ----------------------------------------------------------------------------- */

static void output(const Planner *p, double x, double y, double vx, double vy, int32_t mode,
                   double obstacle, PlannerOutputs *out) {
    out->x_ref = x;
    out->y_ref = y;
    out->vx_ref = vx;
    out->vy_ref = vy;
    out->u1_ref = sqrt(vx * vx + vy * vy);
    out->u2_ref = atan2(vy, vx);
    out->tau = p->tau;
    out->mode = mode;
    out->obstacle = obstacle;
}

int planner_step(Planner *p, const ControllersConfig *config, const Sensor *sensor, int64_t k,
                 double t, Point position, PlannerOutputs *out, char *message) {
    Work w;
    double x, y, vx, vy, s;
    int joining;
    resolve_work(&w, p, config, message);
    if (k == 0 && p->settings.sync_enabled) {
        reference_at(&p->settings.reference, t, &x, &y, &vx, &vy);
        if (distance_between(position, (Point){x, y}) > p->settings.sync_threshold &&
            synchronise_reference(p, t, position, t, t + p->settings.sync_window, message)) {
            return 1;
        }
    }
    if (sensor->n_seen != p->n_known) {
        int new_one = learn(&w, sensor);
        if (new_one < 0 || (new_one && replan(&w, t, position))) {
            return 1;
        }
    }
    if (!p->has_bypass && pushed_in(p, config, position)) {
        if (plan(&w, t, position, 0, 0.0, NULL)) { /* the car leaves the zone first */
            return 1;
        }
    }
    if (p->has_bypass && !p->bypass.started && t + p->tau >= p->bypass.r_start) {
        p->bypass.started = 1;
        p->bypass.started_t = t;
    }
    if (!p->has_bypass || !p->bypass.started) {
        joining = active_reference(p, t, &x, &y, &vx, &vy);
        output(p, x, y, vx, vy, joining ? CONTROLLERS_REJOIN : CONTROLLERS_TRACKING,
               p->has_bypass ? (double)p->bypass.obstacle : -1.0, out);
        return 0;
    }
    s = p->bypass.speed * (t - p->bypass.started_t);
    if (s < bypass_cumulative(p)[p->bypass.n_points - 1]) {
        Point here, tangent;
        int32_t mode = s >= p->bypass.rejoin_s       ? CONTROLLERS_REJOIN
                       : p->bypass.side == SIDE_LEFT ? CONTROLLERS_BYPASS_LEFT
                                                     : CONTROLLERS_BYPASS_RIGHT;
        point_at(bypass_path(p), bypass_cumulative(p), p->bypass.n_points, s, &here, &tangent);
        output(p, here.x, here.y, p->bypass.speed * tangent.x, p->bypass.speed * tangent.y, mode,
               (double)p->bypass.obstacle, out);
        return 0;
    }
    if (finish(&w, t, position)) {
        return 1;
    }
    joining = active_reference(p, t, &x, &y, &vx, &vy);
    output(p, x, y, vx, vy, joining ? CONTROLLERS_REJOIN : CONTROLLERS_TRACKING, -1.0, out);
    return 0;
}

/* ---- checks of a restored state ------------------------------------------------------------- */

int planner_check(const Planner *p, const ControllersConfig *config, int32_t n_seen,
                  char *message) {
    PlannerSettings expected;
    int32_t k, j;
    planner_settings(config, &expected);
    if (memcmp(&p->settings, &expected, sizeof(expected)) != 0) {
        return fail(message, "state: the planner's settings are not its config's");
    }
    if (p->n_known < 0 || p->n_known > n_seen) {
        return fail(message, "state: the planner knows %d obstacles, the sensor saw %d",
                    (int)p->n_known, (int)n_seen);
    }
    for (k = 0; k < p->n_known; k++) {
        int32_t id = p->known[k];
        if (id < 0 || id >= config->obstacle_count) {
            return fail(message, "state: the planner knows obstacle %d of %d", (int)id,
                        (int)config->obstacle_count);
        }
        for (j = 0; j < k; j++) {
            if (p->known[j] == id) {
                return fail(message, "state: the planner knows obstacle %d twice", (int)id);
            }
        }
        if (p->zones[id].count < 3 || p->zones[id].count > ZONE_CAPACITY) {
            return fail(message, "state: the danger zone of obstacle %d has %d points", (int)id,
                        (int)p->zones[id].count);
        }
    }
    if (p->has_bypass) {
        const char *json = AT_CONST(char, p, p->path_json);
        if (p->bypass.n_points < 2 || p->bypass.n_points > p->settings.sizes.path_capacity) {
            return fail(message, "state: a bypass of %d points", (int)p->bypass.n_points);
        }
        if (p->bypass.obstacle < 0 || p->bypass.obstacle >= config->obstacle_count ||
            (p->bypass.side != SIDE_LEFT && p->bypass.side != SIDE_RIGHT)) {
            return fail(message, "state: a bypass of obstacle %d on side %d",
                        (int)p->bypass.obstacle, (int)p->bypass.side);
        }
        if (p->bypass.json_length >= p->settings.sizes.json_capacity ||
            json[p->bypass.json_length] != '\0') {
            return fail(message, "state: the bypass's path text is not terminated");
        }
    }
    return 0;
}
