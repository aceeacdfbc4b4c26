"""Foxglove scene topics from a run's signals, under Foxglove's published schemas.

A player re-delivers, after a seek or a play from anywhere, only the newest message of each
topic, and the 3D panel clears its scene on a seek. So every topic here holds its whole state
in each message, and what is drawn once lives on a topic of its own:

- `/tf` (foxglove.FrameTransform), every TF_EVERY_S: world -> car (the true position, heading
  u2); the 3D panel interpolates between transforms, so the car moves smoothly, and the signals
  of every step are on /plant;
- `/scene/static` (foxglove.SceneUpdate), once at t = 0: the original reference path and the car
  (fixed to its frame);
- `/scene/obstacles`, at t = 0 and whenever the sensor reports a new obstacle: every obstacle
  and its danger zone (grey until detected, then red with a blue zone);
- `/scene/bypass`, whenever the planner's `path` changes: the bypass, the active reference
  while it leaves the original one (none: an empty scene);
- `/scene/trail`, every TRAIL_EVERY_S: the car's path so far, one entity of at most
  2 TRAIL_POINTS points (sampled every 0.05 s; when it has 2 TRAIL_POINTS points every other
  one is dropped and the sampling period doubles), so that each message has a bounded size
  and the topic grows linearly with the run.

Every SceneUpdate on the changing topics starts with a deletion of all the topic's entities,
so a message is the topic's state, whatever was received before it.
"""

from __future__ import annotations

import json
import math

import numpy as np

from controllers.geometry import Circle

WORLD, CAR = "world", "car"
TF_EVERY_S = 0.05
TRAIL_EVERY_S = 0.5
TRAIL_SAMPLE_S = 0.05
TRAIL_POINTS = 64  # the trail keeps between TRAIL_POINTS and 2 TRAIL_POINTS points once that many are drawn
GREY = {"r": 0.55, "g": 0.55, "b": 0.55, "a": 0.6}
RED = {"r": 0.85, "g": 0.1, "b": 0.1, "a": 1.0}
REFERENCE_RED = {"r": 0.9, "g": 0.2, "b": 0.2, "a": 0.9}
BLUE = {"r": 0.1, "g": 0.3, "b": 0.95, "a": 1.0}
GREEN = {"r": 0.1, "g": 0.75, "b": 0.2, "a": 1.0}
CAR_COLOUR = {"r": 0.95, "g": 0.65, "b": 0.1, "a": 1.0}
TRAIL = {"r": 0.15, "g": 0.15, "b": 0.15, "a": 1.0}
LINE_STRIP, LINE_LOOP = 0, 1
DELETE_ALL = 1

TOPICS = {
    "/tf": "foxglove.FrameTransform",
    "/scene/static": "foxglove.SceneUpdate",
    "/scene/obstacles": "foxglove.SceneUpdate",
    "/scene/bypass": "foxglove.SceneUpdate",
    "/scene/trail": "foxglove.SceneUpdate",
}


def _time(ns: int) -> dict:
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def _pose(x=0.0, y=0.0, z=0.0, heading=0.0) -> dict:
    return {"position": {"x": x, "y": y, "z": z},
            "orientation": {"x": 0.0, "y": 0.0, "z": math.sin(heading / 2), "w": math.cos(heading / 2)}}


def _point(x, y, z=0.0) -> dict:
    return {"x": float(x), "y": float(y), "z": z}


def _line(points, color, thickness=0.05, kind=LINE_STRIP) -> dict:
    """A line of points ({x, y, z} dicts) in the entity's frame."""
    return {"type": kind, "pose": _pose(), "thickness": thickness, "scale_invariant": False,
            "points": points, "color": color, "colors": [], "indices": []}


def _entity(entity_id: str, ns: int, frame: str = WORLD, frame_locked: bool = False, **primitives) -> dict:
    entity = {"timestamp": _time(ns), "frame_id": frame, "id": entity_id, "lifetime": {"sec": 0, "nsec": 0},
              "frame_locked": frame_locked, "metadata": []}
    for kind in ("arrows", "cubes", "spheres", "cylinders", "lines", "triangles", "texts", "models"):
        entity[kind] = primitives.get(kind, [])
    return entity


def _update(ns: int, entities: list[dict]) -> dict:
    """A SceneUpdate that replaces every entity of its topic with `entities`."""
    return {"deletions": [{"timestamp": _time(ns), "type": DELETE_ALL, "id": ""}], "entities": entities}


def _obstacle_entities(index: int, obstacle, margin: float, ns: int, seen: bool) -> list[dict]:
    """The obstacle (a cylinder or a polygon outline) and its danger zone's outline."""
    color = RED if seen else GREY
    if isinstance(obstacle, Circle):
        (cx, cy), d = obstacle.center_m, 2.0 * obstacle.radius_m
        body = _entity(f"obstacle-{index}", ns, cylinders=[{
            "pose": _pose(cx, cy, 0.25), "size": {"x": d, "y": d, "z": 0.5},
            "bottom_scale": 1.0, "top_scale": 1.0, "color": color}])
    else:
        outline = [_point(x, y) for x, y in obstacle.vertices_m]
        body = _entity(f"obstacle-{index}", ns, lines=[_line(outline, color, 0.08, LINE_LOOP)])
    zone = [_point(x, y) for x, y in obstacle.zone_polygon(margin)]
    return [body, _entity(f"zone-{index}", ns, lines=[_line(zone, BLUE if seen else GREY, 0.04, LINE_LOOP)])]


class Trail:
    """The car's path so far, at most 2 TRAIL_POINTS points: sampled every `every` steps (a
    multiple of the frames' period, when the car's frame is written); when full, every other
    point goes and the sampling period doubles."""

    def __init__(self, every: int):
        self.every = every
        self.points: list[dict] = []

    def sample(self, k: int, x: float, y: float) -> None:
        if k % self.every == 0:
            self.points.append(_point(round(x, 3), round(y, 3), 0.02))
            if len(self.points) == 2 * TRAIL_POINTS:
                self.points = self.points[::2]
                self.every *= 2

    def entity(self, ns: int, x: float, y: float) -> dict:
        """The trail up to the car's position now."""
        points = [*self.points, _point(x, y, 0.02)]
        return _entity("trail", ns, lines=[_line(points, TRAIL, 0.04)])


class Scene:
    """Produces the scene messages of a run, step by step, from its signals."""

    topics = TOPICS

    def __init__(self, scenario):
        self.reference = scenario.reference
        self.obstacles = list(scenario.obstacles)
        self.margin = scenario.avoidance.margin_m
        self.stop_time = scenario.simulation.stop_time_s
        self.step_ns = round(scenario.simulation.step_s * 1e9)
        # in steps: the trail is sampled and sent at frame steps only
        self.tf_every = max(1, round(TF_EVERY_S / scenario.simulation.step_s))
        self.trail_every = self.tf_every * max(1, round(TRAIL_EVERY_S / TF_EVERY_S))
        self.trail = Trail(self.tf_every * max(1, round(TRAIL_SAMPLE_S / TF_EVERY_S)))
        self._seen: set[int] = set()
        self._path = "[]"
        # the /tf message, updated in place at every step
        self._stamp = _time(0)
        self._at = {"x": 0.0, "y": 0.0, "z": 0.0}
        self._turn = {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}
        self._tf_only = [("/tf", {"timestamp": self._stamp, "parent_frame_id": WORLD, "child_frame_id": CAR,
                                  "translation": self._at, "rotation": self._turn})]

    def _static(self, ns: int) -> dict:
        times = np.linspace(0.0, self.stop_time * 1.25, 500)
        x, y = self.reference.positions(times)
        return _update(ns, [
            _entity("reference", ns, lines=[_line([_point(a, b) for a, b in zip(x, y)], REFERENCE_RED, 0.03)]),
            _entity("car", ns, frame=CAR, frame_locked=True, cubes=[{
                "pose": _pose(0.0, 0.0, 0.1), "size": {"x": 0.5, "y": 0.3, "z": 0.2}, "color": CAR_COLOUR}]),
        ])

    def _obstacles(self, ns: int) -> dict:
        entities = []
        for i, obstacle in enumerate(self.obstacles):
            entities += _obstacle_entities(i, obstacle, self.margin, ns, seen=i in self._seen)
        return _update(ns, entities)

    def _bypass(self, ns: int) -> dict:
        points = [_point(x, y, 0.01) for x, y in json.loads(self._path)]
        return _update(ns, [_entity("bypass", ns, lines=[_line(points, GREEN, 0.06)])] if points else [])

    def messages(self, k: int, t: float, signals) -> list[tuple[str, dict]]:
        planner, sensor = signals.get("planner"), signals.get("sensor")
        frame = k % self.tf_every == 0
        seen = sensor is not None and sensor["n_detected"] > len(self._seen)
        path = planner is not None and planner["path"] != self._path
        if not (frame or seen or path):
            return []  # the common step: nothing to draw that the last frame does not show
        ns = k * self.step_ns
        plant = signals["plant"]
        x, y, heading = plant["x"], plant["y"], plant["u2"]
        messages = []
        if frame:
            self._stamp["sec"], self._stamp["nsec"] = divmod(ns, 1_000_000_000)
            self._at["x"], self._at["y"] = x, y
            self._turn["z"], self._turn["w"] = math.sin(heading / 2), math.cos(heading / 2)
            self.trail.sample(k, x, y)
            messages += self._tf_only
        if k == 0:
            messages.append(("/scene/static", self._static(ns)))
        if k == 0 or seen:
            if seen:
                self._seen |= {item["id"] for item in json.loads(sensor["detected"])}
            messages.append(("/scene/obstacles", self._obstacles(ns)))
        if k == 0 or path:
            if path:
                self._path = planner["path"]
            messages.append(("/scene/bypass", self._bypass(ns)))
        if k % self.trail_every == 0:
            messages.append(("/scene/trail", _update(ns, [self.trail.entity(ns, x, y)])))
        return messages
