"""Foxglove scene topics from a run's signals: `/tf` (foxglove.FrameTransform, world -> car)
at every step, and `/scene` (foxglove.SceneUpdate) with the car, the reference path, the
active path with its bypass, each obstacle and its danger zone, and the trail.

Entities that do not change are written once; an obstacle and its danger zone again when the
sensor first reports it, the active path when the planner's `path` changes, and once per
simulated second the trail's stretch of that second, as an entity of its own (`trail-<s>`), so
that /scene grows linearly with the run. Messages follow Foxglove's published JSON Schemas of
those types.
"""

from __future__ import annotations

import json
import math

import numpy as np

from controllers.geometry import Circle, obstacle_from_dict

WORLD, CAR = "world", "car"
TRAIL_EVERY_S = 1.0
GREY = {"r": 0.55, "g": 0.55, "b": 0.55, "a": 0.5}
RED = {"r": 0.85, "g": 0.1, "b": 0.1, "a": 1.0}
DASHED_RED = {"r": 0.9, "g": 0.2, "b": 0.2, "a": 0.9}
BLUE = {"r": 0.1, "g": 0.3, "b": 0.95, "a": 1.0}
GREEN = {"r": 0.1, "g": 0.75, "b": 0.2, "a": 1.0}
CAR_COLOUR = {"r": 0.95, "g": 0.65, "b": 0.1, "a": 1.0}
TRAIL = {"r": 0.2, "g": 0.2, "b": 0.2, "a": 0.9}
LINE_STRIP, LINE_LOOP = 0, 1

# The schemas registered with the scene channels: the Foxglove type names, which is how
# Foxglove recognises them; the full definitions are Foxglove's published JSON Schemas.
SCHEMAS = {
    "/tf": ("foxglove.FrameTransform", "A transform between two reference frames (Foxglove well-known schema)"),
    "/scene": ("foxglove.SceneUpdate", "An update to the entities of a 3D scene (Foxglove well-known schema)"),
}


def _time(ns: int) -> dict:
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def _pose(x=0.0, y=0.0, z=0.0, heading=0.0) -> dict:
    return {"position": {"x": x, "y": y, "z": z},
            "orientation": {"x": 0.0, "y": 0.0, "z": math.sin(heading / 2), "w": math.cos(heading / 2)}}


def _line(points, color, thickness=0.05, kind=LINE_STRIP, z=0.0) -> dict:
    return {"type": kind, "pose": _pose(), "thickness": thickness, "scale_invariant": False,
            "points": [{"x": float(x), "y": float(y), "z": z} for x, y in points],
            "color": color, "colors": [], "indices": []}


def _entity(entity_id: str, ns: int, frame: str = WORLD, frame_locked: bool = False, **primitives) -> dict:
    entity = {"timestamp": _time(ns), "frame_id": frame, "id": entity_id, "lifetime": {"sec": 0, "nsec": 0},
              "frame_locked": frame_locked, "metadata": []}
    for kind in ("arrows", "cubes", "spheres", "cylinders", "lines", "triangles", "texts", "models"):
        entity[kind] = primitives.get(kind, [])
    return entity


def _obstacle_entities(index: int, obstacle, margin: float, ns: int, seen: bool) -> list[dict]:
    color = RED if seen else GREY
    if isinstance(obstacle, Circle):
        (cx, cy), d = obstacle.center_m, 2.0 * obstacle.radius_m
        body = _entity(f"obstacle-{index}", ns, cylinders=[{
            "pose": _pose(cx, cy, 0.25), "size": {"x": d, "y": d, "z": 0.5},
            "bottom_scale": 1.0, "top_scale": 1.0, "color": color}])
    else:
        body = _entity(f"obstacle-{index}", ns, lines=[_line(obstacle.vertices_m, color, 0.08, LINE_LOOP)])
    entities = [body]
    if seen:
        zone = obstacle.zone_polygon(margin)
        entities.append(_entity(f"zone-{index}", ns, lines=[_line(zone, BLUE, 0.04, LINE_LOOP)]))
    return entities


class Scene:
    """Produces the scene messages of a run, step by step, from its signals."""

    topics = SCHEMAS

    def __init__(self, scenario):
        self.reference = scenario.reference
        self.obstacles = list(scenario.obstacles)
        self.margin = scenario.avoidance.margin_m
        self.stop_time = scenario.simulation.stop_time_s
        self.step_ns = round(scenario.simulation.step_s * 1e9)
        self.trail_every = max(1, round(TRAIL_EVERY_S / scenario.simulation.step_s))
        self._trail: list[tuple[float, float]] = []
        self._seen = 0
        self._path = "[]"
        # the /tf message, updated in place at every step
        self._time = {"sec": 0, "nsec": 0}
        self._translation = {"x": 0.0, "y": 0.0, "z": 0.0}
        self._rotation = {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}
        self._tf = {"timestamp": self._time, "parent_frame_id": WORLD, "child_frame_id": CAR,
                    "translation": self._translation, "rotation": self._rotation}
        self._tf_only = [("/tf", self._tf)]

    def _first(self, ns: int) -> list[dict]:
        times = np.linspace(0.0, self.stop_time * 1.25, 500)
        x, y = self.reference.positions(times)
        entities = [_entity("reference", ns, lines=[_line(zip(x, y), DASHED_RED, 0.03)]),
                    _entity("car", ns, frame=CAR, frame_locked=True, cubes=[{
                        "pose": _pose(0.0, 0.0, 0.1), "size": {"x": 0.5, "y": 0.3, "z": 0.2}, "color": CAR_COLOUR}])]
        for i, obstacle in enumerate(self.obstacles):
            entities += _obstacle_entities(i, obstacle, self.margin, ns, seen=False)
        return entities

    def messages(self, k: int, t: float, signals) -> list[tuple[str, dict]]:
        ns = k * self.step_ns
        plant = signals["plant"]
        x, y, heading = plant["x"], plant["y"], plant["u2"]
        self._time["sec"], self._time["nsec"] = divmod(ns, 1_000_000_000)
        self._translation["x"], self._translation["y"] = x, y
        self._rotation["z"], self._rotation["w"] = math.sin(heading / 2), math.cos(heading / 2)
        if k % 5 == 0:
            self._trail.append((x, y))
        sensor, planner = signals.get("sensor"), signals.get("planner")
        seen = sensor is not None and sensor["n_detected"] > self._seen
        path = planner is not None and planner["path"] != self._path
        if k > 0 and not seen and not path and (k + 1) % self.trail_every:
            return self._tf_only  # the common step: only the car moved
        entities, deletions = (self._first(ns) if k == 0 else []), []
        if seen:
            for item in json.loads(sensor["detected"])[self._seen:]:
                entities += _obstacle_entities(item["id"], obstacle_from_dict(item), self.margin, ns, seen=True)
            self._seen = int(sensor["n_detected"])
        if path:
            self._path = planner["path"]
            points = json.loads(self._path)
            if points:
                entities.append(_entity("active-path", ns, lines=[_line(points, GREEN, 0.06, z=0.01)]))
            else:
                deletions.append({"timestamp": _time(ns), "type": 0, "id": "active-path"})
        if (k + 1) % self.trail_every == 0:  # the last second's stretch: the message stays this size
            second = (k + 1) // self.trail_every
            entities.append(_entity(f"trail-{second}", ns, lines=[_line(self._trail, TRAIL, 0.03, z=0.02)]))
            self._trail = self._trail[-1:]  # the next stretch starts where this one ends
        if entities or deletions:
            return [*self._tf_only, ("/scene", {"deletions": deletions, "entities": entities})]
        return self._tf_only
