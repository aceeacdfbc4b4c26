/*
 * Obstacles, danger zones and the taut-string bypass (controllers/geometry.py,
 * docs/algorithms.md section 6).
 *
 * A danger zone is the obstacle grown by the safety margin m: a circle of radius R + m, or a
 * convex polygon offset by m with rounded corners. For the bypass each zone is replaced by a
 * convex polygon that CONTAINS it (arcs are circumscribed), so that a path outside the
 * polygon is outside the zone. A length is sqrt(dx^2 + dy^2).
 */
#include "internal.h"

#include <math.h>
#include <stdlib.h>

/* Arc subdivision of danger-zone polygons: 5 degrees, as math.radians(5.0) computes it. */
#define ARC_STEP_RAD (5.0 * (PI / 180.0))

static double length_of(double dx, double dy) { return sqrt(dx * dx + dy * dy); }

static double segment_distance(Point p, Point a, Point b) {
    double ex = b.x - a.x, ey = b.y - a.y;
    double length2 = ex * ex + ey * ey;
    double s = length2 == 0.0
                   ? 0.0
                   : py_max(0.0, py_min(1.0, ((p.x - a.x) * ex + (p.y - a.y) * ey) / length2));
    return length_of(p.x - a.x - s * ex, p.y - a.y - s * ey);
}

/* Signed distance from p to the boundary of a convex CCW polygon (negative inside). */
double polygon_distance(Point p, const Point *polygon, int n) {
    int inside = 1, i;
    double best = INFINITY;
    for (i = 0; i < n; i++) {
        Point a = polygon[i], b = polygon[(i + 1) % n];
        double ex = b.x - a.x, ey = b.y - a.y;
        if (ex * (p.y - a.y) - ey * (p.x - a.x) < 0.0) {
            inside = 0;
        }
        best = py_min(best, segment_distance(p, a, b));
    }
    return inside ? -best : best;
}

/* Circle: |p - c| - R. Polygon: as polygon_distance. */
double obstacle_distance(const ControllersObstacle *o, Point p) {
    Point vertices[CONTROLLERS_MAX_VERTICES];
    int32_t i;
    if (o->kind == CONTROLLERS_CIRCLE) {
        return length_of(p.x - o->center_x, p.y - o->center_y) - o->radius;
    }
    for (i = 0; i < o->vertex_count; i++) {
        vertices[i].x = o->vertex[i].x;
        vertices[i].y = o->vertex[i].y;
    }
    return polygon_distance(p, vertices, o->vertex_count);
}

/* Angle of the outward normal of edge a -> b of a counter-clockwise polygon. */
static double outward_normal_angle(ControllersVertex a, ControllersVertex b) {
    return atan2(-(b.x - a.x), b.y - a.y);
}

/* Segments of an arc: max(1, ceil(span / ARC_STEP - 1e-9)). */
static int arc_segments(double span) { return (int)py_max(1.0, ceil(span / ARC_STEP_RAD - 1e-9)); }

/* Points on a polygonal line that stays outside the arc of `radius` from `start` to `end`:
 * the vertices of the circumscribed polygon (radius / cos(step / 2) at the mid-angles), plus,
 * for an open arc, the tangent end points. Returns the number of points written. */
static int arc_points(double cx, double cy, double radius, double start, double end, int closed,
                      Point *out) {
    double span = end - start;
    int n = arc_segments(span), i, count = 0;
    double step = span / (double)n;
    double r = radius / cos(step / 2.0);
    if (!closed) {
        out[count].x = cx + radius * cos(start);
        out[count].y = cy + radius * sin(start);
        count++;
    }
    for (i = 0; i < n; i++) {
        double angle = start + ((double)i + 0.5) * step;
        out[count].x = cx + r * cos(angle);
        out[count].y = cy + r * sin(angle);
        count++;
    }
    if (!closed) {
        out[count].x = cx + radius * cos(end);
        out[count].y = cy + radius * sin(end);
        count++;
    }
    return count;
}

/* The arc of each corner of a polygon: from the normal of the edge before to the normal of the
 * edge after, counter-clockwise. */
static void corner_angles(const ControllersObstacle *o, int32_t i, double *start, double *end) {
    int32_t n = o->vertex_count;
    ControllersVertex before = o->vertex[(i + n - 1) % n], v = o->vertex[i];
    ControllersVertex after = o->vertex[(i + 1) % n];
    *start = outward_normal_angle(before, v);
    *end = outward_normal_angle(v, after);
    while (*end < *start) {
        *end += 2.0 * PI;
    }
}

int zone_point_bound(const ControllersObstacle *o) {
    int32_t i;
    int count = 0;
    if (o->kind == CONTROLLERS_CIRCLE) {
        return arc_segments(2.0 * PI - 0.0);
    }
    for (i = 0; i < o->vertex_count; i++) {
        double start, end;
        corner_angles(o, i, &start, &end);
        count += arc_segments(end - start) + 2;
    }
    return count > o->vertex_count ? count : o->vertex_count;
}

/* Circle: the circumscribed polygon of the circle of radius R + margin (72 points, CCW).
 * Polygon: the convex hull of the rounded corners of the polygon offset by margin (its
 * vertices themselves for margin <= 0). */
int zone_polygon(const ControllersObstacle *o, double margin, Point *zone, int capacity,
                 HullWork *work) {
    int32_t i;
    int count = 0;
    if (zone_point_bound(o) > capacity || zone_point_bound(o) > work->capacity) {
        return -1;
    }
    if (o->kind == CONTROLLERS_CIRCLE) {
        return arc_points(o->center_x, o->center_y, o->radius + margin, 0.0, 2.0 * PI, 1, zone);
    }
    if (margin <= 0.0) {
        for (i = 0; i < o->vertex_count; i++) {
            zone[i].x = o->vertex[i].x;
            zone[i].y = o->vertex[i].y;
        }
        return o->vertex_count;
    }
    for (i = 0; i < o->vertex_count; i++) {
        double start, end;
        corner_angles(o, i, &start, &end);
        count += arc_points(o->vertex[i].x, o->vertex[i].y, margin, start, end, 0, zone + count);
    }
    return convex_hull(zone, count, zone, work); /* the hull may overwrite its input */
}

/* sorted(set(points)): by x, then y; of equal points the first given is kept (the one a set
 * keeps), so ties go by the input order. */
static int compare_points(const void *pa, const void *pb) {
    const OrderedPoint *a = pa, *b = pb;
    if (a->x != b->x) {
        return a->x < b->x ? -1 : 1;
    }
    if (a->y != b->y) {
        return a->y < b->y ? -1 : 1;
    }
    return a->order < b->order ? -1 : (a->order > b->order ? 1 : 0);
}

static double cross(Point o, Point a, Point b) {
    return (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x);
}

/* The convex hull, counter-clockwise, without collinear points (Andrew's monotone chain):
 * the lower chain left to right, then the upper chain right to left, each popping while the
 * turn is not strictly to the left (cross <= 0). The input is copied first, so `hull` may be
 * `points`. Returns the hull's size, or -1 when n exceeds the work space. */
int convex_hull(const Point *points, int n, Point *hull, HullWork *work) {
    OrderedPoint *sorted = work->sorted;
    Point *lower = work->lower, *upper = work->upper;
    int i, m = 0, n_lower = 0, n_upper = 0, count = 0;
    if (n > work->capacity) {
        return -1;
    }
    for (i = 0; i < n; i++) {
        sorted[i].x = points[i].x;
        sorted[i].y = points[i].y;
        sorted[i].order = i;
        sorted[i].unused = 0;
    }
    qsort(sorted, (size_t)n, sizeof(*sorted), compare_points);
    for (i = 0; i < n; i++) { /* drop the repeats */
        if (m == 0 || sorted[i].x != sorted[m - 1].x || sorted[i].y != sorted[m - 1].y) {
            sorted[m++] = sorted[i];
        }
    }
    if (m <= 2) {
        for (i = 0; i < m; i++) {
            hull[i].x = sorted[i].x;
            hull[i].y = sorted[i].y;
        }
        return m;
    }
    for (i = 0; i < m; i++) {
        Point p = {sorted[i].x, sorted[i].y};
        while (n_lower >= 2 && cross(lower[n_lower - 2], lower[n_lower - 1], p) <= 0.0) {
            n_lower--;
        }
        lower[n_lower++] = p;
    }
    for (i = m - 1; i >= 0; i--) {
        Point p = {sorted[i].x, sorted[i].y};
        while (n_upper >= 2 && cross(upper[n_upper - 2], upper[n_upper - 1], p) <= 0.0) {
            n_upper--;
        }
        upper[n_upper++] = p;
    }
    for (i = 0; i < n_lower - 1; i++) {
        hull[count++] = lower[i];
    }
    for (i = 0; i < n_upper - 1; i++) {
        hull[count++] = upper[i];
    }
    return count;
}

/* lengths[0] = 0, lengths[i + 1] = lengths[i] + |path[i + 1] - path[i]|. */
void cumulative_lengths(const Point *path, int n, double *lengths) {
    int i;
    lengths[0] = 0.0;
    for (i = 0; i + 1 < n; i++) {
        lengths[i + 1] =
            lengths[i] + length_of(path[i + 1].x - path[i].x, path[i + 1].y - path[i].y);
    }
}

/* The length, summed in order from the first segment (as cumulative_lengths). */
double polyline_length(const Point *path, int n) {
    double total = 0.0;
    int i;
    for (i = 0; i + 1 < n; i++) {
        total = total + length_of(path[i + 1].x - path[i].x, path[i + 1].y - path[i].y);
    }
    return total;
}

static int index_of(const Point *hull, int n, Point p) {
    int i;
    for (i = 0; i < n; i++) {
        if (hull[i].x == p.x && hull[i].y == p.y) {
            return i;
        }
    }
    return -1;
}

/* The taut strings from a to b around a convex zone polygon: (left, right).
 *
 * Both a and b lie outside the zone and the segment a-b crosses it, so both are vertices of
 * the convex hull of the zone and {a, b}. Walking that hull counter-clockwise keeps the zone
 * on the left: the chain from a to b that way passes the zone on the RIGHT of the direction
 * of travel; the other way round it passes on the LEFT. Each chain is tangent - boundary -
 * tangent: the shortest path on its side. */
int bypass_chains(Point a, Point b, const Point *zone, int n, Point *joined, HullWork *work,
                  Point *left, int *n_left, Point *right, int *n_right, char *message) {
    int i, j, m, k;
    for (k = 0; k < n; k++) {
        joined[k] = zone[k];
    }
    joined[n] = a;
    joined[n + 1] = b;
    m = convex_hull(joined, n + 2, joined, work);
    if (m < 0) {
        return fail(message, "planner: the bypassed zones have more points than the work space");
    }
    i = index_of(joined, m, a);
    j = index_of(joined, m, b);
    if (i < 0 || j < 0) {
        return fail(message,
                    "planner: a bypass end (%.17g, %.17g) is not a vertex of the hull "
                    "of the zone and the ends",
                    i < 0 ? a.x : b.x, i < 0 ? a.y : b.y);
    }
    *n_right = ((j - i) % m + m) % m + 1; /* counter-clockwise from a to b */
    for (k = 0; k < *n_right; k++) {
        right[k] = joined[(i + k) % m];
    }
    *n_left = ((i - j) % m + m) % m + 1; /* clockwise */
    for (k = 0; k < *n_left; k++) {
        left[k] = joined[((i - k) % m + m) % m];
    }
    return 0;
}

/* Whether the segment a-b enters the interior of the convex CCW polygon: an end inside, or no
 * separating axis (one of the polygon's edges, or the segment's own line, with everything on
 * one side). */
int segment_crosses(Point a, Point b, const Point *polygon, int n) {
    int k, all_nonnegative = 1, all_nonpositive = 1;
    if (polygon_distance(a, polygon, n) < 0.0 || polygon_distance(b, polygon, n) < 0.0) {
        return 1;
    }
    for (k = 0; k < n; k++) {
        Point p = polygon[k], q = polygon[(k + 1) % n];
        if (cross(p, q, a) <= 0.0 && cross(p, q, b) <= 0.0) {
            return 0;
        }
    }
    for (k = 0; k < n; k++) {
        double side = cross(a, b, polygon[k]);
        all_nonnegative = all_nonnegative && side >= 0.0;
        all_nonpositive = all_nonpositive && side <= 0.0;
    }
    return !(all_nonnegative || all_nonpositive);
}

/* The point at arc length s on a polyline (n >= 2 points) and the unit tangent there; the
 * segment by bisection, cumulative[lo] <= s < cumulative[hi]. */
void point_at(const Point *path, const double *cumulative, int n, double s, Point *point,
              Point *tangent) {
    int lo = 0, hi = n - 1;
    double length, u;
    Point a, b;
    s = py_min(py_max(s, 0.0), cumulative[n - 1]);
    while (hi - lo > 1) {
        int mid = (lo + hi) / 2;
        if (cumulative[mid] <= s) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    a = path[lo];
    b = path[lo + 1];
    length = cumulative[lo + 1] - cumulative[lo];
    u = length > 0 ? (s - cumulative[lo]) / length : 0.0;
    if (length > 0) {
        tangent->x = (b.x - a.x) / length;
        tangent->y = (b.y - a.y) / length;
    } else {
        tangent->x = 1.0;
        tangent->y = 0.0;
    }
    point->x = a.x + u * (b.x - a.x);
    point->y = a.y + u * (b.y - a.y);
}

/* The unit direction straight away from the obstacle at p. Outside it, from its nearest point
 * to p (for a circle, radial); a p inside a polygon, from the vertex mean (summed in order)
 * through p; (1, 0) when p is that point:
 *
 *     n = (p - q) / |p - q|,   q = the centre, the nearest point, or the vertex mean. */
Point away_from(const ControllersObstacle *o, Point p) {
    double dx, dy, length;
    int32_t i, n = o->vertex_count;
    Point out = {1.0, 0.0};
    if (o->kind == CONTROLLERS_CIRCLE) {
        dx = p.x - o->center_x;
        dy = p.y - o->center_y;
    } else if (obstacle_distance(o, p) <= 0.0) {
        double mx = 0.0, my = 0.0;
        for (i = 0; i < n; i++) {
            mx = mx + o->vertex[i].x;
            my = my + o->vertex[i].y;
        }
        dx = p.x - mx / (double)n;
        dy = p.y - my / (double)n;
    } else {
        dx = INFINITY;
        dy = INFINITY;
        for (i = 0; i < n; i++) {
            ControllersVertex a = o->vertex[i], b = o->vertex[(i + 1) % n];
            double ex = b.x - a.x, ey = b.y - a.y;
            double length2 = ex * ex + ey * ey;
            double u =
                length2 == 0.0
                    ? 0.0
                    : py_max(0.0, py_min(1.0, ((p.x - a.x) * ex + (p.y - a.y) * ey) / length2));
            double fx = p.x - a.x - u * ex, fy = p.y - a.y - u * ey; /* nearest point -> p */
            if (length_of(fx, fy) < length_of(dx, dy)) {
                dx = fx;
                dy = fy;
            }
        }
    }
    length = length_of(dx, dy);
    if (length > 0.0) {
        out.x = dx / length;
        out.y = dy / length;
    }
    return out;
}

/* The stretch [s_in, s_out] of the ray p + s d (s >= 0, d a unit vector) inside a convex CCW
 * polygon (Cyrus-Beck clipping); s_in > s_out when the ray misses it. Edge i, with outward
 * unit normal n_i through vertex a_i, meets the ray at
 *
 *     s_i = n_i . (a_i - p) / (n_i . d),
 *
 * entering when n_i . d < 0 (s_in the largest, 0 at least), leaving when n_i . d > 0 (s_out
 * the smallest); a ray parallel to an edge and outside it misses: (inf, 0). */
void ray_span(Point p, Point direction, const Point *polygon, int n, double *s_in, double *s_out) {
    int i;
    *s_in = 0.0;
    *s_out = INFINITY;
    for (i = 0; i < n; i++) {
        Point a = polygon[i], b = polygon[(i + 1) % n];
        double ex = b.x - a.x, ey = b.y - a.y;
        double length = length_of(ex, ey), nx, ny, towards, gap;
        if (length == 0.0) {
            continue;
        }
        nx = ey / length;
        ny = -ex / length;
        towards = nx * direction.x + ny * direction.y;
        gap = nx * (a.x - p.x) + ny * (a.y - p.y); /* >= 0 when p is on the inner side */
        if (towards == 0.0) {
            if (gap < 0.0) {
                *s_in = INFINITY;
                *s_out = 0.0;
                return;
            }
        } else if (towards < 0.0) {
            *s_in = py_max(*s_in, gap / towards);
        } else {
            *s_out = py_min(*s_out, gap / towards);
        }
    }
}

/* Where the ray p + s d from p inside a convex CCW polygon leaves it, `clearance` further:
 * p + (max(s_out, 0) + clearance) d. */
Point ray_exit(Point p, Point direction, const Point *zone, int n, double clearance) {
    double s_in, s_out, s;
    Point out;
    ray_span(p, direction, zone, n, &s_in, &s_out);
    s = py_max(s_out, 0.0) + clearance;
    out.x = p.x + s * direction.x;
    out.y = p.y + s * direction.y;
    return out;
}

/* The bottom and top of a convex polygon along the vertical lines at x[0..m-1] (+inf and -inf
 * where a line misses the polygon): each non-vertical edge a -> b gives, for the x within it,
 * y = a.y + (x - a.x) (b.y - a.y) / (b.x - a.x). */
void vertical_extent(const Point *zone, int n, const double *x, int m, double *bottom,
                     double *top) {
    int i, j;
    for (j = 0; j < m; j++) {
        bottom[j] = INFINITY;
        top[j] = -INFINITY;
    }
    for (i = 0; i < n; i++) {
        Point a = zone[i], b = zone[(i + 1) % n];
        double lo = py_min(a.x, b.x), hi = py_max(a.x, b.x), dy = b.y - a.y, dx = b.x - a.x;
        if (a.x == b.x) {
            continue;
        }
        for (j = 0; j < m; j++) {
            if (x[j] >= lo && x[j] <= hi) {
                double y = a.y + (x[j] - a.x) * dy / dx;
                bottom[j] = np_minimum(bottom[j], y);
                top[j] = np_maximum(top[j], y);
            }
        }
    }
}

/* The highest function below `ceiling` whose slope stays within +-slope (x increasing):
 *
 *     E(x_i) = min over j of ( ceiling_j + slope |x_i - x_j| ),
 *
 * in two passes of running minima (forward: slope x_i + min_{j<=i} (c_j - slope x_j);
 * backward: -slope x_i + min_{j>=i} (c_j + slope x_j)). */
void lipschitz_below(const double *x, const double *ceiling, int m, double slope, double *envelope,
                     double *backward) {
    int i;
    double running = 0.0;
    for (i = 0; i < m; i++) {
        double v = ceiling[i] - slope * x[i];
        running = i == 0 ? v : np_minimum(running, v);
        envelope[i] = slope * x[i] + running;
    }
    for (i = m - 1; i >= 0; i--) {
        double v = ceiling[i] + slope * x[i];
        running = i == m - 1 ? v : np_minimum(running, v);
        backward[i] = -slope * x[i] + running;
    }
    for (i = 0; i < m; i++) {
        envelope[i] = np_minimum(envelope[i], backward[i]);
    }
}

/* The polyline without the points that lie on the segment between their neighbours (within
 * 1e-4 m); the first and last points are kept (a single point is given twice, as the Python
 * does). Returns the number kept. */
int collinear_free(const Point *points, int n, Point *kept) {
    const double tolerance = 1e-4;
    int i, count = 0;
    kept[count++] = points[0];
    for (i = 1; i < n - 1; i++) {
        Point a = kept[count - 1], p = points[i], b = points[i + 1];
        double ex = b.x - a.x, ey = b.y - a.y;
        double length = length_of(ex, ey);
        if (length == 0.0 || fabs(ex * (p.y - a.y) - ey * (p.x - a.x)) / length > tolerance) {
            kept[count++] = p;
        }
    }
    kept[count++] = points[n - 1];
    return count;
}
