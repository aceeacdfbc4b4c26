"""Obstacles, danger zones and the taut-string bypass (docs/algorithms.md section 6).

Points are (x, y) tuples in metres. A danger zone is the obstacle grown by the safety margin m:
a circle of radius R + m, or a convex polygon offset by m with rounded corners. For the bypass
each zone is replaced by a convex polygon that CONTAINS it (arcs are circumscribed), so that a
path outside the polygon is outside the zone.

A length is sqrt(dx^2 + dy^2) written out, here and in every controller, rather than
math.hypot, whose algorithm (and last bit) changed between Python versions: plain IEEE
operations give the same bits in any Python and in the C model (controllers/c/).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

POSITIVE = {"min_exclusive": 0.0}

Point = tuple[float, float]

# Arc subdivision of danger-zone polygons: 5 degrees.
ARC_STEP_RAD = math.radians(5.0)


@dataclass(frozen=True)
class Circle:
    kind: str = "circle"
    center_m: tuple[float, float] = (0.0, 0.0)
    radius_m: float = field(default=1.0, metadata=POSITIVE)

    def distance(self, p: Point) -> float:
        """Signed distance from p to the boundary (negative inside)."""
        dx, dy = p[0] - self.center_m[0], p[1] - self.center_m[1]
        return math.sqrt(dx * dx + dy * dy) - self.radius_m

    def zone_polygon(self, margin: float) -> list[Point]:
        """A convex polygon containing the circle of radius R + margin (counter-clockwise)."""
        return _arc_points(self.center_m, self.radius_m + margin, 0.0, 2.0 * math.pi, closed=True)


@dataclass(frozen=True)
class Polygon:
    """A convex polygon; the scenario parser stores the vertices counter-clockwise."""

    kind: str = "polygon"
    vertices_m: tuple[tuple[float, float], ...] = ()

    def distance(self, p: Point) -> float:
        """Signed distance from p to the boundary (negative inside), for a convex CCW polygon."""
        vertices = self.vertices_m
        inside = True
        best = math.inf
        for i, a in enumerate(vertices):
            b = vertices[(i + 1) % len(vertices)]
            ex, ey = b[0] - a[0], b[1] - a[1]
            if ex * (p[1] - a[1]) - ey * (p[0] - a[0]) < 0.0:
                inside = False
            best = min(best, _segment_distance(p, a, b))
        return -best if inside else best

    def zone_polygon(self, margin: float) -> list[Point]:
        """A convex polygon containing the polygon offset by margin with rounded corners (CCW)."""
        vertices = self.vertices_m
        if margin <= 0.0:
            return list(vertices)
        points = []
        n = len(vertices)
        for i, v in enumerate(vertices):
            before, after = vertices[i - 1], vertices[(i + 1) % n]
            start = _outward_normal_angle(before, v)
            end = _outward_normal_angle(v, after)
            while end < start:
                end += 2.0 * math.pi
            points.extend(_arc_points(v, margin, start, end, closed=False))
        return convex_hull(points)


def _outward_normal_angle(a: Point, b: Point) -> float:
    """Angle of the outward normal of edge a -> b of a counter-clockwise polygon."""
    return math.atan2(-(b[0] - a[0]), b[1] - a[1])


def _arc_points(center: Point, radius: float, start: float, end: float, closed: bool) -> list[Point]:
    """Points on a polygonal line that stays outside the arc of `radius` from `start` to `end`:
    the vertices of the circumscribed polygon, plus the tangent end points."""
    span = end - start
    n = max(1, math.ceil(span / ARC_STEP_RAD - 1e-9))
    step = span / n
    if closed:
        r = radius / math.cos(step / 2.0)
        return [(center[0] + r * math.cos(start + (i + 0.5) * step), center[1] + r * math.sin(start + (i + 0.5) * step))
                for i in range(n)]
    r = radius / math.cos(step / 2.0)
    points = [(center[0] + radius * math.cos(start), center[1] + radius * math.sin(start))]
    points += [(center[0] + r * math.cos(start + (i + 0.5) * step), center[1] + r * math.sin(start + (i + 0.5) * step))
               for i in range(n)]
    points.append((center[0] + radius * math.cos(end), center[1] + radius * math.sin(end)))
    return points


def _segment_distance(p: Point, a: Point, b: Point) -> float:
    ex, ey = b[0] - a[0], b[1] - a[1]
    length2 = ex * ex + ey * ey
    s = 0.0 if length2 == 0.0 else max(0.0, min(1.0, ((p[0] - a[0]) * ex + (p[1] - a[1]) * ey) / length2))
    dx, dy = p[0] - a[0] - s * ex, p[1] - a[1] - s * ey
    return math.sqrt(dx * dx + dy * dy)


def _cross(o: Point, a: Point, b: Point) -> float:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def convex_hull(points) -> list[Point]:
    """The convex hull, counter-clockwise, without collinear points (Andrew's monotone chain)."""
    pts = sorted(set(points))
    if len(pts) <= 2:
        return pts
    lower, upper = [], []
    for p in pts:
        while len(lower) >= 2 and _cross(lower[-2], lower[-1], p) <= 0.0:
            lower.pop()
        lower.append(p)
    for p in reversed(pts):
        while len(upper) >= 2 and _cross(upper[-2], upper[-1], p) <= 0.0:
            upper.pop()
        upper.append(p)
    return lower[:-1] + upper[:-1]


def polygon_distance(p: Point, polygon: list[Point]) -> float:
    """Signed distance from p to a convex CCW polygon (negative inside)."""
    return Polygon(vertices_m=tuple(polygon)).distance(p)


def polyline_length(path: list[Point]) -> float:
    """The length, summed in order from the first segment (as cumulative_lengths; the built-in
    sum compensates its rounding from Python 3.12 on)."""
    return cumulative_lengths(path)[-1]


def bypass_chains(a: Point, b: Point, zone: list[Point]) -> tuple[list[Point], list[Point]]:
    """The taut strings from a to b around a convex zone polygon: (left, right).

    Both a and b lie outside the zone and the segment a-b crosses it, so both are vertices of
    the convex hull of the zone and {a, b}. Walking that hull counter-clockwise keeps the zone
    on the left: the chain from a to b that way passes the zone on the RIGHT of the direction
    of travel; the other way round it passes on the LEFT. Each chain is tangent - boundary -
    tangent: the shortest path on its side.
    """
    hull = convex_hull([*zone, a, b])
    i, j = hull.index(a), hull.index(b)
    n = len(hull)
    ccw = [hull[(i + k) % n] for k in range((j - i) % n + 1)]
    cw = [hull[(i - k) % n] for k in range((i - j) % n + 1)]
    return cw, ccw


def segment_crosses(a: Point, b: Point, polygon: list[Point]) -> bool:
    """Whether the segment a-b enters the interior of the convex CCW polygon."""
    if polygon_distance(a, polygon) < 0.0 or polygon_distance(b, polygon) < 0.0:
        return True
    # separating axis: the segment misses the polygon if one of the polygon's edges, or the
    # segment's own line, has everything on one side
    n = len(polygon)
    for k in range(n):
        p, q = polygon[k], polygon[(k + 1) % n]
        if _cross(p, q, a) <= 0.0 and _cross(p, q, b) <= 0.0:
            return False
    sides = [_cross(a, b, p) for p in polygon]
    return not (all(s >= 0.0 for s in sides) or all(s <= 0.0 for s in sides))


def point_at(path: list[Point], cumulative: list[float], s: float) -> tuple[Point, Point]:
    """The point at arc length s on a polyline and the unit tangent there."""
    s = min(max(s, 0.0), cumulative[-1])
    lo, hi = 0, len(cumulative) - 1
    while hi - lo > 1:  # bisection: cumulative[lo] <= s < cumulative[hi]
        mid = (lo + hi) // 2
        if cumulative[mid] <= s:
            lo = mid
        else:
            hi = mid
    k = lo
    a, b = path[k], path[k + 1]
    length = cumulative[k + 1] - cumulative[k]
    u = (s - cumulative[k]) / length if length > 0 else 0.0
    tangent = ((b[0] - a[0]) / length, (b[1] - a[1]) / length) if length > 0 else (1.0, 0.0)
    return (a[0] + u * (b[0] - a[0]), a[1] + u * (b[1] - a[1])), tangent


def cumulative_lengths(path: list[Point]) -> list[float]:
    lengths = [0.0]
    for a, b in zip(path, path[1:]):
        dx, dy = b[0] - a[0], b[1] - a[1]
        lengths.append(lengths[-1] + math.sqrt(dx * dx + dy * dy))
    return lengths


OBSTACLES = {"circle": Circle, "polygon": Polygon}


def obstacle_from_dict(data: dict):
    """An obstacle from its plain-data form (as in JSON: lists for points, `kind` naming the type)."""
    fields = {key: value for key, value in data.items() if key != "id"}
    if "center_m" in fields:
        fields["center_m"] = tuple(fields["center_m"])
    if "vertices_m" in fields:
        fields["vertices_m"] = tuple(tuple(v) for v in fields["vertices_m"])
    return OBSTACLES[fields["kind"]](**fields)


def away_from(obstacle, p: Point) -> Point:
    """The unit direction straight away from the obstacle at p. Outside the obstacle, from its
    nearest point to p: the direction in which the distance to it grows fastest (for a circle,
    radial). A p inside a polygon (a measured position that noise put there; the car itself
    never is): from the vertex mean through p, along which the distance to a convex obstacle
    grows once out of it; noise on p hardly turns it, whereas the nearest side from inside may
    be one along which the car lies."""
    if isinstance(obstacle, Circle):
        cx, cy = obstacle.center_m
        dx, dy = p[0] - cx, p[1] - cy
    elif obstacle.distance(p) <= 0.0:
        vertices = obstacle.vertices_m
        mx = my = 0.0
        for v in vertices:  # summed in order (the built-in sum compensates from Python 3.12 on)
            mx, my = mx + v[0], my + v[1]
        dx, dy = p[0] - mx / len(vertices), p[1] - my / len(vertices)
    else:
        dx, dy = math.inf, math.inf
        vertices = obstacle.vertices_m
        for i, a in enumerate(vertices):
            b = vertices[(i + 1) % len(vertices)]
            ex, ey = b[0] - a[0], b[1] - a[1]
            length2 = ex * ex + ey * ey
            u = 0.0 if length2 == 0.0 else max(0.0, min(1.0, ((p[0] - a[0]) * ex + (p[1] - a[1]) * ey) / length2))
            fx, fy = p[0] - a[0] - u * ex, p[1] - a[1] - u * ey  # from the nearest point of this side to p
            if math.sqrt(fx * fx + fy * fy) < math.sqrt(dx * dx + dy * dy):
                dx, dy = fx, fy
    length = math.sqrt(dx * dx + dy * dy)
    return (dx / length, dy / length) if length > 0.0 else (1.0, 0.0)


def ray_span(p: Point, direction: Point, polygon: list[Point]) -> tuple[float, float]:
    """The stretch [s_in, s_out] of the ray p + s d (s >= 0, d a unit vector) inside a convex CCW
    polygon (Cyrus-Beck clipping); s_in > s_out when the ray misses it. Edge i, with outward
    unit normal n_i through vertex a_i, bounds the half-plane n_i . (q - a_i) <= 0; the ray
    meets its line at s_i = n_i . (a_i - p) / (n_i . d), entering it when n_i . d < 0 and
    leaving it when n_i . d > 0: s_in is the largest entering s_i (0 at least), s_out the
    smallest leaving one."""
    s_in, s_out = 0.0, math.inf
    n = len(polygon)
    for i in range(n):
        a, b = polygon[i], polygon[(i + 1) % n]
        ex, ey = b[0] - a[0], b[1] - a[1]
        length = math.sqrt(ex * ex + ey * ey)
        if length == 0.0:
            continue
        nx, ny = ey / length, -ex / length
        towards = nx * direction[0] + ny * direction[1]
        gap = nx * (a[0] - p[0]) + ny * (a[1] - p[1])  # >= 0 when p is on the inner side of edge i
        if towards == 0.0:
            if gap < 0.0:
                return math.inf, 0.0  # parallel to edge i and outside it: the ray misses
        elif towards < 0.0:
            s_in = max(s_in, gap / towards)
        else:
            s_out = min(s_out, gap / towards)
    return s_in, s_out


def ray_exit(p: Point, direction: Point, zone: list[Point], clearance: float = 0.02) -> Point:
    """Where the ray p + s d (d a unit vector) from p inside a convex CCW polygon leaves it
    (ray_span's s_out), `clearance` further along the ray."""
    s = max(ray_span(p, direction, zone)[1], 0.0) + clearance
    return p[0] + s * direction[0], p[1] + s * direction[1]


def vertical_extent(zone: list[Point], x):
    """The bottom and top of a convex polygon along the vertical lines at x (arrays; +inf and
    -inf where a line misses the polygon)."""
    x = np.asarray(x, dtype=float)
    bottom, top = np.full(x.shape, np.inf), np.full(x.shape, -np.inf)
    n = len(zone)
    for i in range(n):
        (ax, ay), (bx, by) = zone[i], zone[(i + 1) % n]
        if ax == bx:
            continue
        inside = (x >= min(ax, bx)) & (x <= max(ax, bx))
        y = ay + (x[inside] - ax) * (by - ay) / (bx - ax)
        bottom[inside] = np.minimum(bottom[inside], y)
        top[inside] = np.maximum(top[inside], y)
    return bottom, top


def lipschitz_below(x, ceiling, slope: float):
    """The highest function below `ceiling` whose slope stays within +-slope (x increasing):

        E(x_i) = min over j of ( ceiling_j + slope |x_i - x_j| ),

    in two passes of running minima (forward: slope x_i + min_{j<=i} (c_j - slope x_j);
    backward: -slope x_i + min_{j>=i} (c_j + slope x_j))."""
    x, c = np.asarray(x, dtype=float), np.asarray(ceiling, dtype=float)
    forward = slope * x + np.minimum.accumulate(c - slope * x)
    backward = -slope * x + np.minimum.accumulate((c + slope * x)[::-1])[::-1]
    return np.minimum(forward, backward)


def collinear_free(points: list[Point], tolerance: float = 1e-4) -> list[Point]:
    """The polyline without the points that lie on the segment between their neighbours."""
    kept = [points[0]]
    for i in range(1, len(points) - 1):
        a, p, b = kept[-1], points[i], points[i + 1]
        ex, ey = b[0] - a[0], b[1] - a[1]
        length = math.sqrt(ex * ex + ey * ey)
        if length == 0.0 or abs(ex * (p[1] - a[1]) - ey * (p[0] - a[0])) / length > tolerance:
            kept.append(p)
    kept.append(points[-1])
    return kept
