/*
 * What the files of the C controllers share: points, Python's float semantics, and each
 * block's state. Nothing here is exported from the library.
 *
 * Buffers whose size depends on the config sit in the instance's memory after its head, and
 * a state struct finds them by a self-relative offset: the distance in bytes from the struct
 * to the buffer. Both move together when the state is copied, so a copy needs no fix-up.
 */
#ifndef DUBINS_CONTROLLERS_INTERNAL_H
#define DUBINS_CONTROLLERS_INTERNAL_H

#include "controllers.h"

#if defined(__GNUC__) && !defined(_WIN32)
#define INTERNAL __attribute__((visibility("hidden")))
#define FORMAT_PRINTF(a, b) __attribute__((format(printf, a, b)))
#else
#define INTERNAL
#define FORMAT_PRINTF(a, b)
#endif

#define PI 3.14159265358979323846

typedef struct {
    double x, y;
} Point;

/* The buffer `offset` bytes after the struct at `owner`. */
#define AT(type, owner, offset) ((type *)(void *)((unsigned char *)(owner) + (offset)))
#define AT_CONST(type, owner, offset)                                                              \
    ((const type *)(const void *)((const unsigned char *)(owner) + (offset)))
/* The self-relative offset of `buffer` from the struct at `owner`. */
#define OFFSET(owner, buffer) ((uint64_t)((unsigned char *)(buffer) - (unsigned char *)(owner)))

/* Write the message (at most CONTROLLERS_MESSAGE_LENGTH bytes) and return 1. */
INTERNAL int fail(char *message, const char *format, ...) FORMAT_PRINTF(2, 3);

/* ---- pyfloat.c: Python's float semantics -------------------------------------------- */

/* Python's min(a, b) and max(a, b): the first argument unless the second is smaller
 * (larger); numpy's minimum and maximum: a NaN first argument wins, then the first on ties. */
static inline double py_min(double a, double b) { return b < a ? b : a; }
static inline double py_max(double a, double b) { return b > a ? b : a; }
static inline double np_minimum(double a, double b) { return (a <= b || a != a) ? a : b; }
static inline double np_maximum(double a, double b) { return (a >= b || a != a) ? a : b; }

/* round(x): to the nearest integer, halves to even. */
INTERNAL double py_round(double x);
/* round(x, 3): correctly rounded to 3 decimals. */
INTERNAL double py_round3(double x);
/* repr(x) of a finite x: the shortest digits that read back as x, in Python's layout. */
#define PY_REPR_SIZE 32
INTERNAL int py_repr(double x, char out[PY_REPR_SIZE]);

/* ---- json.c: text the way Python's json.dumps writes it ------------------------------- */

typedef struct {
    char *data;
    size_t capacity; /* bytes of data, the NUL included */
    size_t length;
    int overflow; /* set when something did not fit: the text is then cut */
} Text;

INTERNAL void text_start(Text *text, char *data, size_t capacity);
INTERNAL void text_add(Text *text, const char *s);
INTERNAL void text_int(Text *text, long value);
INTERNAL void text_float(Text *text, double value); /* NaN, Infinity, -Infinity, else repr */

/* ---- references.c ------------------------------------------------------------------- */

/* The reference's call at time t: position and velocity. */
INTERNAL void reference_at(const ControllersReference *r, double t, double *x, double *y,
                           double *vx, double *vy);
/* One element of the reference's `positions` (equal to the call's position). */
INTERNAL Point reference_position(const ControllersReference *r, double t);

/* ---- synchronisation.c -------------------------------------------------------------- */

/* The most points of a grid along the reference (synchronisation, reference length). */
#define SYNCHRONISE_MAX_SAMPLES 1e8

INTERNAL int synchronise(const ControllersReference *r, Point position, double r_low, double r_high,
                         double resolution_s, double *r_star, char *message);

/* ---- geometry.c --------------------------------------------------------------------- */

/* Points of a danger-zone polygon at most: the arcs of a circle (72 at 5 degrees) or of a
 * polygon's corners (72 + one per vertex) plus the two tangent ends per vertex, with room. */
#define ZONE_CAPACITY (80 + 3 * CONTROLLERS_MAX_VERTICES)

typedef struct {
    double x, y;
    int32_t order; /* the index in the input, which breaks ties as Python's set() does */
    int32_t unused;
} OrderedPoint;

/* Work space of convex_hull: room for `capacity` points in each array. */
typedef struct {
    OrderedPoint *sorted;
    Point *lower, *upper;
    int capacity;
} HullWork;

INTERNAL double obstacle_distance(const ControllersObstacle *o, Point p);
INTERNAL double polygon_distance(Point p, const Point *polygon, int n);
/* The points zone_polygon gives for this obstacle at any margin > 0, at most. */
INTERNAL int zone_point_bound(const ControllersObstacle *o);
/* The danger-zone polygon (counter-clockwise); its number of points, or -1 when more than
 * `capacity` (or than the hull work space) would be needed. */
INTERNAL int zone_polygon(const ControllersObstacle *o, double margin, Point *zone, int capacity,
                          HullWork *work);
INTERNAL int convex_hull(const Point *points, int n, Point *hull, HullWork *work);
INTERNAL void cumulative_lengths(const Point *path, int n, double *lengths);
INTERNAL double polyline_length(const Point *path, int n);
/* The taut strings round `zone` from a to b. `joined` has room for n + 2 points and the hull
 * work space for as many; left and right for n + 2 each. 0, or 1 with a message when a or b
 * is not a vertex of the hull. */
INTERNAL int bypass_chains(Point a, Point b, const Point *zone, int n, Point *joined,
                           HullWork *work, Point *left, int *n_left, Point *right, int *n_right,
                           char *message);
INTERNAL int segment_crosses(Point a, Point b, const Point *polygon, int n);
INTERNAL void point_at(const Point *path, const double *cumulative, int n, double s, Point *point,
                       Point *tangent);
/* The unit direction straight away from the obstacle at p. */
INTERNAL Point away_from(const ControllersObstacle *o, Point p);
/* The stretch [s_in, s_out] of the ray p + s d inside a convex CCW polygon (s_in > s_out: it
 * misses). */
INTERNAL void ray_span(Point p, Point direction, const Point *polygon, int n, double *s_in,
                       double *s_out);
/* Where the ray p + s d leaves the polygon, `clearance` further along it (0.02 in Python). */
INTERNAL Point ray_exit(Point p, Point direction, const Point *zone, int n, double clearance);
INTERNAL void vertical_extent(const Point *zone, int n, const double *x, int m, double *bottom,
                              double *top);
/* The envelope into `envelope`, with `backward` as work space (m values each). */
INTERNAL void lipschitz_below(const double *x, const double *ceiling, int m, double slope,
                              double *envelope, double *backward);
INTERNAL int collinear_free(const Point *points, int n, Point *kept);

/* ---- estimator.c -------------------------------------------------------------------- */

typedef struct {
    int32_t n;    /* N = round(T / Ts) */
    int32_t rows; /* N + 1 */
    int64_t count;
    double row[4];    /* the row being filled: y of each channel, then u of each channel */
    uint64_t ring;    /* offset of rows x 4 doubles: the last N + 1 rows */
    uint64_t weights; /* offset of 2 x (2 rows) doubles: per channel, the weight of each term */
} Estimator;

/* Doubles of the buffer that an estimator of window n needs. */
INTERNAL size_t estimator_buffer_doubles(int32_t n);
INTERNAL void estimator_init(Estimator *e, int32_t n, double ts, double alpha_x, double alpha_y,
                             double *buffer);
INTERNAL int estimator_full(const Estimator *e);
INTERNAL void estimator_estimate(Estimator *e, double y_x, double y_y, double *fhat_x,
                                 double *fhat_y);
INTERNAL void estimator_apply(Estimator *e, double u_x, double u_y);

/* ---- heol.c, mfpc.c, pure_pursuit.c ---------------------------------------------------- */

typedef struct {
    double x_meas, y_meas, x_ref, y_ref, vx_ref, vy_ref;
} TrackerInputs;

typedef struct {
    double u1, u2, Fhat_x, Fhat_y;
} TrackerOutputs;

typedef struct {
    double gain_x, gain_y;
    Estimator estimator;
} Heol;

INTERNAL void heol_init(Heol *h, const ControllersController *c, double ts, double *buffer);
INTERNAL void heol_step(Heol *h, const TrackerInputs *in, TrackerOutputs *out);

typedef struct {
    double alpha_x, alpha_y, u2_limit, u1_min, ts;
    double gain_x, gain_y;
    double previous_x, previous_y; /* the previous reference, while the window fills */
    int32_t has_previous;
    int32_t unused;
    Estimator estimator;
} Mfpc;

INTERNAL double mfpc_gain(double alpha, double horizon_s, double weight_q, double weight_r);
INTERNAL double mfpc_command(double e, double fhat, double alpha, double gain);
INTERNAL double mfpc_speed(double e, double fhat, double alpha, double gain, double floor_);
INTERNAL void mfpc_init(Mfpc *m, const ControllersController *c, double ts, double *buffer);
INTERNAL void mfpc_step(Mfpc *m, const TrackerInputs *in, TrackerOutputs *out);

typedef struct {
    double lookahead;
} PurePursuit;

INTERNAL void pure_pursuit_init(PurePursuit *p, const ControllersController *c);
INTERNAL void pure_pursuit_step(const PurePursuit *p, const TrackerInputs *in, TrackerOutputs *out);

/* ---- sensor.c ----------------------------------------------------------------------- */

typedef struct {
    double sensing_range;
    int32_t n_seen;
    int32_t seen[CONTROLLERS_MAX_OBSTACLES]; /* ids in the order seen */
    int32_t unused;
    uint64_t report;          /* offset of the `detected` text */
    uint64_t report_capacity; /* its bytes, the NUL included */
    uint64_t report_length;
} Sensor;

/* Bytes of the `detected` text for every obstacle of the config, the NUL included. */
INTERNAL size_t sensor_report_capacity(const ControllersConfig *config);
INTERNAL void sensor_init(Sensor *s, const ControllersConfig *config, char *report,
                          size_t capacity);
INTERNAL int sensor_step(Sensor *s, const ControllersConfig *config, Point position, char *message);
INTERNAL const char *sensor_report(const Sensor *s);

/* ---- planner.c ---------------------------------------------------------------------- */

enum { SIDE_SHORTER = 0, SIDE_LEFT = 1, SIDE_RIGHT = 2 };

#define HORIZON_S 20.0 /* the planner searches the reference this far ahead [s] */
/* Samples of the horizon: round(20 / Ts) + 1 (a double, as it may be large). */
#define HORIZON_SAMPLES(step_s) (py_round(HORIZON_S / (step_s)) + 1.0)

typedef struct {
    int32_t count;
    int32_t unused;
    Point points[ZONE_CAPACITY];
} Zone;

/* A planned detour (the Python Bypass); its points, cumulative lengths and JSON text are in
 * the planner's buffers. */
typedef struct {
    double rejoin_s;  /* arc length where the final tangent back to the reference starts */
    double speed;     /* [m/s] */
    double r_start;   /* reference time where it starts on the reference */
    double r_low;     /* reference time where the reference was left */
    double t_b;       /* reference time of the rejoin point B */
    double started_t; /* clock time it started, when started */
    int32_t n_points;
    int32_t side; /* SIDE_LEFT or SIDE_RIGHT */
    int32_t obstacle;
    int32_t started;
    uint64_t json_length;
} Bypass;

typedef struct {
    double start_t, duration, offset_x, offset_y;
} Junction;

/* Sizes of the planner's buffers, from the config. */
typedef struct {
    int32_t horizon_samples;  /* round(horizon / Ts) + 1 */
    int32_t path_capacity;    /* points of a bypass */
    int32_t cluster_capacity; /* points of every zone together, and two */
    int32_t unused;
    uint64_t json_capacity; /* bytes of the path's JSON, the NUL included */
} PlannerSizes;

/* What the planner takes from the config (planner_settings derives it). */
typedef struct {
    ControllersReference reference;
    double ts, margin, lead, horizon, heading_limit, sync_threshold, sync_window;
    int32_t side, has_heading_limit, sync_enabled;
    int32_t unused;
    PlannerSizes sizes;
} PlannerSettings;

typedef struct {
    PlannerSettings settings;
    /* state */
    double tau;
    int32_t n_known;                          /* obstacles taken in from the sensor */
    int32_t known[CONTROLLERS_MAX_OBSTACLES]; /* their ids, in the order seen */
    uint8_t handled[CONTROLLERS_MAX_OBSTACLES];
    int32_t has_bypass, has_junction;
    Bypass bypass;
    Junction junction;
    Zone zones[CONTROLLERS_MAX_OBSTACLES]; /* by obstacle id, for the known ones */
    /* offsets of the bypass's buffers (state) */
    uint64_t path, cumulative, path_json;
    /* offset of the planning work space (not state: its content does not outlive a step) */
    uint64_t work;
} Planner;

INTERNAL void planner_sizes(const ControllersConfig *config, PlannerSizes *sizes);
INTERNAL void planner_settings(const ControllersConfig *config, PlannerSettings *settings);
/* Bytes of the bypass's buffers (state) and of the work space (not state). */
INTERNAL size_t planner_state_bytes(const PlannerSizes *sizes);
INTERNAL size_t planner_work_bytes(const PlannerSizes *sizes);
INTERNAL void planner_init(Planner *p, const ControllersConfig *config, unsigned char *state,
                           unsigned char *work);

typedef struct {
    double x_ref, y_ref, vx_ref, vy_ref, u1_ref, u2_ref, tau, obstacle;
    int32_t mode;
} PlannerOutputs;

INTERNAL int planner_step(Planner *p, const ControllersConfig *config, const Sensor *sensor,
                          int64_t k, double t, Point position, PlannerOutputs *out, char *message);
INTERNAL const char *planner_path(const Planner *p);
INTERNAL size_t planner_path_length(const Planner *p);
/* 0 when the planner's settings are its config's and its counters and indices are within its
 * buffers, else 1 with a message. */
INTERNAL int planner_check(const Planner *p, const ControllersConfig *config, int32_t n_seen,
                           char *message);

#endif
