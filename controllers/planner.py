"""The planner block: reference + synchronisation + avoidance -> the active reference.

Modes (the `mode` output):

- ``tracking``: the active reference is the original one at reference time r = t + tau;
- ``bypass_left`` / ``bypass_right``: a taut string (tangent - boundary - tangent) around the
  danger zone of the obstacle(s) that the reference crosses, passing them on the left or on the
  right of the direction of travel, followed at constant speed;
- ``rejoin``: the last tangent of the bypass, back onto the original reference, and the
  junction that joins the car to a synchronised reference.

A car that starts in a danger zone, or is pushed deep into one while tracking, first leaves it
(see _taut_detour and _limited_detour), then goes round it as above. A car that is in a zone or
off its reference (an off-path start without synchronisation, a junction) when a bypass is
planned gets it from where it is, at once (see _plan).

Synchronisation (docs/algorithms.md section 5): at start, when the car is farther than the threshold
from its reference and synchronisation is enabled; and at the end of every bypass when the car
is farther than the threshold from the rejoin point. Otherwise the reference continues from the
rejoin point, so the active reference stays continuous.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

import numpy as np

from controllers.geometry import (
    away_from,
    bypass_chains,
    collinear_free,
    convex_hull,
    cumulative_lengths,
    lipschitz_below,
    obstacle_from_dict,
    point_at,
    polygon_distance,
    polyline_length,
    ray_exit,
    ray_span,
    segment_crosses,
    vertical_extent,
)
from controllers.synchronisation import synchronise

INPUTS = {"x_meas": "m", "y_meas": "m", "detected": ""}
OUTPUTS = {
    "x_ref": "m", "y_ref": "m", "vx_ref": "m/s", "vy_ref": "m/s",
    "u1_ref": "m/s", "u2_ref": "rad", "tau": "s", "mode": "", "obstacle": "1", "path": "m",
}


@dataclass
class Bypass:
    """A planned detour: the path from A to B (B on the reference at reference time t_b)."""

    path: list
    cumulative: list
    rejoin_s: float  # arc length where the final tangent back to the reference starts
    speed: float  # [m/s], constant along the path
    r_start: float  # reference time at which the bypass starts on the reference (A = p_ref(r_start))
    r_low: float  # the reference time where the reference was left: the lower bound of resynchronisation
    t_b: float  # reference time of the rejoin point B
    side: str  # "left" or "right"
    obstacle: int  # id of the obstacle the reference crosses first
    started_t: float | None = None  # clock time at which it started

    @property
    def length(self) -> float:
        return self.cumulative[-1]

    def __post_init__(self):
        # the path as a JSON list of [x, y] in metres (mm resolution): the planner's `path` output
        self.path_json = json.dumps([[round(x, 3), round(y, 3)] for x, y in self.path], separators=(",", ":"))


@dataclass
class Junction:
    """A fading offset from the car to the synchronised reference."""

    start_t: float
    duration: float
    offset: tuple


class Planner:
    inputs = INPUTS
    outputs = OUTPUTS

    def __init__(self, reference, ts: float, margin_m: float = 0.5, side: str = "shorter",
                 sync_enabled: bool = False, sync_threshold_m: float = 0.5, sync_window_s: float = 5.0,
                 lead_m: float = 2.0, horizon_s: float = 20.0, heading_limit_rad: float | None = None,
                 name: str = "planner"):
        """heading_limit_rad: the largest |heading| of a bypass, for a tracker that cannot turn
        further (MFPC); None for a tracker without such a limit (the taut string is used)."""
        if side not in ("shorter", "left", "right"):
            raise ValueError(f"side {side!r} must be 'shorter', 'left' or 'right'")
        if heading_limit_rad is not None and not 0.0 < heading_limit_rad < math.pi / 2:
            raise ValueError(f"heading limit {heading_limit_rad} rad must be inside (0, pi/2)")
        self.name = name
        self.reference, self.ts = reference, ts
        self.margin, self.side, self.lead, self.horizon = margin_m, side, lead_m, horizon_s
        self.heading_limit = heading_limit_rad
        self.sync_enabled, self.sync_threshold, self.sync_window = sync_enabled, sync_threshold_m, sync_window_s
        self.tau = 0.0
        self.zones: dict[int, list] = {}  # danger-zone polygons of the detected obstacles, by id
        self.obstacles: dict[int, object] = {}  # the detected obstacles, by id
        self.handled: set[int] = set()  # obstacles bypassed, or not on the reference's way
        self.bypass: Bypass | None = None
        self.junction: Junction | None = None
        self._detected = "[]"

    # -- synchronisation ----------------------------------------------------------------

    def _synchronise(self, t: float, position, r_low: float, r_high: float) -> None:
        """Shift the reference to the nearest point ahead (section 5), and join the car to it.

        The junction adds to the shifted reference an offset that starts at the car and fades
        with the smoothstep sigma(s) = 3 s^2 - 2 s^3 over T_j = 1.5 |offset| / |v_ref|: its extra
        speed is then at most the reference speed, so the car neither rushes nor turns back
        (the paper's 'modified trajectories')."""
        self.tau = synchronise(self.reference, position, r_low, r_high, self.ts) - t
        x, y, vx, vy = self.reference(t + self.tau)
        offset = (position[0] - x, position[1] - y)
        distance = math.sqrt(offset[0] * offset[0] + offset[1] * offset[1])
        duration = 1.5 * distance / max(math.sqrt(vx * vx + vy * vy), 1e-6)
        self.junction = Junction(t, duration, offset) if duration > self.ts else None

    def _active_reference(self, t: float) -> tuple[float, float, float, float, bool]:
        """The original reference at t + tau, plus the fading junction offset; whether it is joining."""
        x, y, vx, vy = self.reference(t + self.tau)
        junction = self.junction
        if junction is None:
            return x, y, vx, vy, False
        s = (t - junction.start_t) / junction.duration
        if s >= 1.0:
            self.junction = None
            return x, y, vx, vy, False
        fade = 1.0 - s * s * (3.0 - 2.0 * s)
        rate = -6.0 * s * (1.0 - s) / junction.duration
        ox, oy = junction.offset
        return x + fade * ox, y + fade * oy, vx + rate * ox, vy + rate * oy, True

    # -- avoidance ------------------------------------------------------------------------

    def _learn(self, detected: str) -> bool:
        """Take in the obstacles the sensor reports; whether there is a new one."""
        new = False
        for item in json.loads(detected):
            if item["id"] not in self.zones:
                self.obstacles[item["id"]] = obstacle_from_dict(item)
                self.zones[item["id"]] = self.obstacles[item["id"]].zone_polygon(self.margin)
                new = True
        return new

    def _inside(self, x: np.ndarray, y: np.ndarray, polygon) -> np.ndarray:
        inside = np.ones(x.shape, dtype=bool)
        for i, a in enumerate(polygon):
            b = polygon[(i + 1) % len(polygon)]
            inside &= (b[0] - a[0]) * (y - a[1]) - (b[1] - a[1]) * (x - a[0]) >= 0.0
        return inside

    def _crossing(self, polygon, r_now: float):
        """(first reference time inside the polygon, reference time it leaves it) ahead, or None."""
        times = r_now + self.ts * np.arange(round(self.horizon / self.ts) + 1)
        x, y = self.reference.positions(times)
        inside = self._inside(x, y, polygon)
        if not inside.any():
            return None
        first = int(np.argmax(inside))
        after = np.flatnonzero(~inside[first:])
        last = first + (int(after[0]) - 1 if after.size else inside.size - 1 - first)
        return float(times[first]), float(times[last])

    def _reference_length(self, r_a: float, r_b: float) -> float:
        """The length of the reference from r_a to r_b: the polyline through n evenly spaced
        reference times, both ends included (numpy's linspace, written out:
        r_i = r_a + i (r_b - r_a) / (n - 1), the last r_b), summed in order (a running sum,
        not numpy's pairwise sum)."""
        n = max(2, round((r_b - r_a) / self.ts) + 1)
        times = r_a + (r_b - r_a) / (n - 1) * np.arange(n)
        times[-1] = r_b
        x, y = self.reference.positions(times)
        dx, dy = np.diff(x), np.diff(y)
        return float(np.cumsum(np.sqrt(dx * dx + dy * dy))[-1])

    def _plan(self, t: float, position, r_from: float | None = None, start_point=None) -> None:
        """Plan a bypass of the first detected zone that the reference crosses ahead of r_from
        (default: the current reference time), or that holds the car.

        Zones that the detour would cross join the bypassed cluster, and the detour goes round
        the convex hull of the cluster. When it is replanned during a bypass it starts at
        `start_point`, the current active reference point. Otherwise it starts from the car, now,
        when the car is not on its way along the reference: in a zone, or farther than the
        synchronisation threshold from the reference point at r_now (an off-path start without
        synchronisation, or a junction in progress), since the way from the car to a point
        ahead on the reference is not planned and may cross the zone. During a junction, "the
        car" is the junction's current point, which started at the car and which the car
        follows: the active reference then does not jump by the measurement noise. The detour
        is a taut string (_taut_detour) for a tracker with no heading limit, else the
        heading-limited detour (_limited_detour).
        """
        r_now = t + self.tau if r_from is None else r_from
        x_now, y_now = self._position(r_now)
        dx, dy = position[0] - x_now, position[1] - y_now
        from_car = start_point is None and math.sqrt(dx * dx + dy * dy) > self.sync_threshold
        if from_car:
            x_j, y_j, _, _, joining = self._active_reference(t)
            if joining:
                position = (x_j, y_j)
        candidates = []
        for obstacle_id, polygon in self.zones.items():
            if obstacle_id in self.handled:
                continue
            crossing = self._crossing(polygon, r_now)
            if crossing is not None:
                candidates.append((crossing[0], obstacle_id))
            elif polygon_distance(position, polygon) < 0.0:
                candidates.append((r_now, obstacle_id))  # the car is in the zone: it leaves it first
            else:
                self.handled.add(obstacle_id)  # not on the way (a detour that meets it goes round it)
        if not candidates:
            self.bypass = None
            return
        _, first = min(candidates)
        cluster = {first}
        for _ in range(len(self.zones)):
            hull = convex_hull([p for i in cluster for p in self.zones[i]])
            entry, exit_ = self._crossing(hull, r_now) or (r_now, r_now)
            detour = None
            if self.heading_limit is not None and start_point is None:
                detour = self._limited_detour(r_now, position, cluster, hull, from_car)
            if detour is None:
                detour = self._taut_detour(r_now, entry, exit_, position, start_point, cluster, hull, from_car)
            path, side, r_a, r_b, starts_now = detour
            crossed = {i for i, polygon in self.zones.items() if i not in cluster and any(
                segment_crosses(p, q, polygon) for p, q in zip(path, path[1:]))}
            if not crossed:
                break
            cluster |= crossed
        cumulative = cumulative_lengths(path)
        # the mean speed of the reference stretch replaced (its speed at r_a if none: a car behind r_now)
        speed = self._reference_length(r_a, r_b) / (r_b - r_a) if r_b > r_a else self._speed(r_a)
        self.handled |= cluster
        self.bypass = Bypass(path=path, cumulative=cumulative, rejoin_s=cumulative[-2], speed=speed,
                             r_start=r_a, r_low=r_now if start_point is not None else r_a, t_b=r_b, side=side,
                             obstacle=first, started_t=t if starts_now else None)

    def _taut_detour(self, r_now: float, entry: float, exit_: float, position, start_point, cluster, hull,
                     from_car: bool):
        """The taut string (tangent - boundary - tangent) round the hull, from a point `lead`
        before it on the reference (or from the car, when that point is passed or in the zone,
        or when `from_car`; or from `start_point`) to a point `lead` after it; the shorter side,
        or the planner's.
        A car inside the zone first leaves it straight away from the obstacle
        (geometry.away_from), to 2 cm beyond the zone's boundary (the heading is the plant's
        input: the car can turn there at once).

        Returns (path, side, r_a, r_b, starts now)."""
        # at least one sample outside the zone on each side, even with no lead
        r_a = max(r_now, entry - max(self.lead / self._speed(entry), self.ts))
        r_b = exit_ + max(self.lead / self._speed(exit_), self.ts)
        a = start_point if start_point is not None else self._position(r_a)
        if from_car or polygon_distance(a, hull) <= 0.0 or polygon_distance(position, hull) < 0.0:
            a = position  # off its way, seen too late, or in the zone: leave from the car's position
        escape = []
        if polygon_distance(a, hull) <= 0.0:
            escape, a = [a], ray_exit(a, away_from(self._nearest(a, cluster), a), hull)
        b = self._position(r_b)
        if segment_crosses(a, b, hull):
            left, right = bypass_chains(a, b, hull)
            side = self.side if self.side != "shorter" else (
                "left" if polyline_length(left) <= polyline_length(right) else "right")
            path = left if side == "left" else right
        else:
            path, side = [a, b], self.side if self.side != "shorter" else "right"
        return escape + path, side, r_a, r_b, bool(escape) or a is position or start_point is not None

    def _limited_detour(self, r_now: float, position, cluster, full, from_car: bool):
        """A detour whose heading stays within +-heading_limit, for a tracker that cannot turn
        further (MFPC, which also needs x to increase: its references here all have dx/dt > 0).

        With s = tan(heading_limit), a path y(x) whose slope stays in [-s, s] is a heading-limited
        path. Passing the zone on the right of travel (+x: below) means y <= bottom(x) of the
        zone, and y <= y_ref(x) elsewhere; the highest such path, the closest to the zone and
        the reference, is the Lipschitz envelope (geometry.lipschitz_below)

            y(x) = min over x' of ( c(x') + s |x - x'| ),   c = min(y_ref, bottom of the zone),

        which leaves the reference where it must, at slope s, and rejoins it after the zone
        (on the left, the same above the zone, mirrored). It starts from the reference point at
        r_now, or from the car when the envelope must leave at once, or always from the car when
        `from_car` (see _plan); the path must start there (y(x_start) = y_start), which fails
        when the zone is too close for slope s.

        A car in the zone first leaves it (_forward_escape): straight away from the obstacle, or
        straight up or down if that is backwards; the envelope starts where it has left.

        The tries, in order, until one works: the planner's side with half the steepest slope,
        then with the steepest (tan(heading_limit)); the other side likewise; then the same with
        a margin of 0.8, 0.6, 0.5, ... 0.1 of the full one, the largest that works (a zone side
        steeper than s right after the point of start).
        None when no try works: the taut string is used.

        full: the convex hull of the cluster's zones at the full margin.

        Returns (path, side, r_a, r_b, starts now) or None."""
        times = r_now + self.ts * np.arange(round(self.horizon / self.ts) + 1)
        x, y = self.reference.positions(times)
        if not np.all(np.diff(x) > 0.0):
            return None
        steepest = math.tan(self.heading_limit)
        escape, car = [], position
        if polygon_distance(position, full) < 0.0:  # in the zone: out of it first, from the car
            escape, car = [position], self._forward_escape(position, cluster, full)
        starts = (car,) if escape or from_car else (None, car)
        preferred = "left" if self.side == "left" else "right"
        sides = (preferred, "right" if preferred == "left" else "left")
        for fraction in (1.0, 0.8, 0.6, 0.5, 0.4, 0.3, 0.2, 0.1):
            hull = full if fraction == 1.0 else convex_hull(
                [p for i in cluster for p in self.obstacles[i].zone_polygon(fraction * self.margin)])
            bottom, top = vertical_extent(hull, x)
            for side in sides:
                for slope in (0.5 * steepest, steepest):
                    for start in starts:
                        detour = self._envelope(times, x, y, bottom, top, side, slope, start)
                        if detour is not None:
                            path, side, r_a, r_b, now = detour
                            return escape + path, side, r_a, r_b, now
        return None

    def _nearest(self, p, cluster):
        """The cluster's obstacle nearest to p."""
        return min((self.obstacles[i] for i in sorted(cluster)), key=lambda o: o.distance(p))

    def _forward_escape(self, position, cluster, zone):
        """Where a car in a zone goes first with a tracker that only moves forward (x
        increasing), to 2 cm beyond the zone's boundary (geometry.ray_exit): straight away from
        the obstacle (geometry.away_from: n) when that is forward (n_x >= 0); else, beside or
        behind the obstacle, straight up or down, which never brings the car closer at first
        and which the tracker follows on its heading clamp, drifting forward. Of the two, the
        way whose drifting version, tilted forward to the heading limit h (direction
        (cos h, +-sin h)), runs farther before it meets the obstacle (a side that leans back
        over the car meets it soon), from 1 mm out of the obstacle along n if noise put the
        measured position inside it; if both run as far (within 1 mm), or miss it, the shorter
        way out of the zone."""
        obstacle = self._nearest(position, cluster)
        nx, ny = away_from(obstacle, position)
        if nx >= 0.0:
            return ray_exit(position, (nx, ny), zone)
        body = obstacle.zone_polygon(0.0)  # the obstacle itself, as a convex polygon containing it
        probe = position if obstacle.distance(position) > 0.0 else ray_exit(position, (nx, ny), body, 0.001)
        h = self.heading_limit
        run, out = {}, {}
        for way in (1.0, -1.0):
            s_in, s_out = ray_span(probe, (math.cos(h), way * math.sin(h)), body)
            run[way] = s_in if s_in <= s_out else math.inf
            out[way] = ray_span(position, (0.0, way), zone)[1]
        tie = run[1.0] == run[-1.0] or abs(run[1.0] - run[-1.0]) <= 0.001  # both miss it (inf), or about as far
        if tie:
            way = 1.0 if out[1.0] < out[-1.0] else -1.0
        else:
            way = 1.0 if run[1.0] > run[-1.0] else -1.0
        return ray_exit(position, (0.0, way), zone)

    def _envelope(self, times, x, y, bottom, top, side: str, slope: float, car):
        """The Lipschitz envelope below (right) or above (left) the zone, from the reference
        point at times[0] or from the car (any point off the reference: the car, or where it has
        left a zone); see _limited_detour. From the reference point it ends where it is back on
        the reference after the zone; from the car likewise, or, when the reference ahead does
        not enter the zone, where it first meets the reference (a heading-limited way back).

        From the car, with E the envelope of the ceiling c (c at the car: the car's own y) and
        x_0 the car's x, the path is

            P(x) = max( E(x), c(x_0) - s (x - x_0) ),

        still of slope within +-s and equal to E wherever the car can start on E; the second
        term is the steepest way from a car on the zone's side of the reference (between the
        two) out to the reference's far side: it may cross the reference, but it must not enter
        the zone (P <= the zone's bound, else None)."""
        sign = 1.0 if side == "right" else -1.0  # the left side is the right side with y -> -y
        zone = bottom if sign > 0 else -top  # the zone's bound (+inf where the vertical misses the zone)
        ceiling = np.minimum(sign * y, zone)
        if car is not None:  # the car's position first, then the reference ahead of it
            ahead = np.flatnonzero(x > car[0] + 1e-9)
            if not ahead.size:
                return None
            times = np.concatenate([[times[0]], times[ahead]])
            x, y = np.concatenate([[car[0]], x[ahead]]), np.concatenate([[car[1]], y[ahead]])
            zone = np.concatenate([[np.inf], zone[ahead]])
            ceiling = np.concatenate([[sign * car[1]], ceiling[ahead]])
        envelope = lipschitz_below(x, ceiling, slope)
        if car is None and envelope[0] < ceiling[0] - 1e-9:
            return None  # cannot leave the reference here with the slope allowed
        if car is not None:
            envelope = np.maximum(envelope, ceiling[0] - slope * (x - x[0]))
            if np.any(envelope > zone + 1e-9):
                return None  # the way from the car enters the zone with the slope allowed
        off = np.abs(envelope - sign * y) > 1e-6  # where the path is not on the reference
        inside = np.flatnonzero(ceiling < sign * y)  # where the reference is in the zone
        if car is None and (not inside.size or off[0]):
            return None
        after = int(inside[0]) if inside.size else 1  # from the car, the car's own point is not a rejoin
        ends = np.flatnonzero(~off[after:])
        if not ends.size:
            return None  # no rejoin within the horizon
        if car is not None:
            first = 0
        else:
            leaves = np.flatnonzero(off[:inside[0] + 1])
            if not leaves.size:
                return None  # the reference grazes the zone, by less than the tolerance of `off`
            first = max(int(leaves[0]) - 1, 0)
        last = after + int(ends[0])
        path = collinear_free([(float(x[k]), float(sign * envelope[k])) for k in range(first, last + 1)])
        return path, side, float(times[first]), float(times[last]), car is not None

    def _position(self, r: float):
        x, y, _, _ = self.reference(r)
        return (x, y)

    def _speed(self, r: float) -> float:
        _, _, vx, vy = self.reference(r)
        return math.sqrt(vx * vx + vy * vy)

    # -- the block ------------------------------------------------------------------------

    def _output(self, x, y, vx, vy, mode, obstacle) -> dict:
        return {"x_ref": x, "y_ref": y, "vx_ref": vx, "vy_ref": vy, "u1_ref": math.sqrt(vx * vx + vy * vy),
                "u2_ref": math.atan2(vy, vx), "tau": self.tau, "mode": mode, "obstacle": obstacle,
                "path": self.bypass.path_json if self.bypass is not None else "[]"}

    def step(self, k: int, t: float, inputs) -> dict:
        position = (inputs["x_meas"], inputs["y_meas"])
        if k == 0 and self.sync_enabled:
            x, y, _, _ = self.reference(t)
            dx, dy = position[0] - x, position[1] - y
            if math.sqrt(dx * dx + dy * dy) > self.sync_threshold:
                self._synchronise(t, position, t, t + self.sync_window)
        if inputs["detected"] != self._detected:
            self._detected = inputs["detected"]
            if self._learn(self._detected):
                self._replan(t, position)
        if self.bypass is None and self._pushed_in(position):
            self._plan(t, position)  # the car leaves the zone first (_plan), then goes round it
        bypass = self.bypass
        if bypass is not None and bypass.started_t is None and t + self.tau >= bypass.r_start:
            bypass.started_t = t
        if bypass is None or bypass.started_t is None:
            x, y, vx, vy, joining = self._active_reference(t)
            return self._output(x, y, vx, vy, "rejoin" if joining else "tracking",
                                float(bypass.obstacle) if bypass else -1.0)
        s = bypass.speed * (t - bypass.started_t)
        if s < bypass.length:
            (x, y), (ex, ey) = point_at(bypass.path, bypass.cumulative, s)
            mode = "rejoin" if s >= bypass.rejoin_s else f"bypass_{bypass.side}"
            return self._output(x, y, bypass.speed * ex, bypass.speed * ey, mode, float(bypass.obstacle))
        self._finish(t, position)
        x, y, vx, vy, joining = self._active_reference(t)
        return self._output(x, y, vx, vy, "rejoin" if joining else "tracking", -1.0)

    def _pushed_in(self, position) -> bool:
        """Whether the car, while tracking, is deep in a danger zone (closer to an obstacle than
        half the margin, so that noise on a zone's edge does not count): that obstacle is no
        longer handled."""
        if not self.obstacles:
            return False
        pushed = {i for i, obstacle in self.obstacles.items() if obstacle.distance(position) < 0.5 * self.margin}
        self.handled -= pushed
        return bool(pushed)

    def _replan(self, t: float, position) -> None:
        """New obstacles: plan, or replan the pending or current bypass if they are in its way."""
        bypass = self.bypass
        if bypass is None:
            self._plan(t, position)
        elif bypass.started_t is None:
            self.handled.discard(bypass.obstacle)
            self._plan(t, position)
        else:
            s = bypass.speed * (t - bypass.started_t)
            here, _ = point_at(bypass.path, bypass.cumulative, s)
            rest = [here] + [p for p, c in zip(bypass.path, bypass.cumulative) if c > s]
            for obstacle_id, polygon in self.zones.items():
                if obstacle_id not in self.handled and any(segment_crosses(p, q, polygon) for p, q in zip(rest, rest[1:])):
                    self._plan(t, position, r_from=bypass.r_low, start_point=here)
                    return

    def _finish(self, t: float, position) -> None:
        """End of a bypass: back on the reference at B, resynchronised if the car is far from B
        (a junction that was in progress when the bypass started is over: the bypass replaced it)."""
        bypass = self.bypass
        self.bypass = None
        self.junction = None
        self.tau = bypass.t_b - t
        b = bypass.path[-1]
        dx, dy = position[0] - b[0], position[1] - b[1]
        if math.sqrt(dx * dx + dy * dy) > self.sync_threshold:
            self._synchronise(t, position, bypass.r_low, bypass.t_b + self.sync_window)
        self._plan(t, position)
