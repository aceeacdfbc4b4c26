"""The one map from a scenario onto the C controllers' configuration (ControllersConfig in
controllers/c/controllers.h): every setting with its name, unit, type, C field, and the way a
scenario gives its value. The later controller FMU takes its parameters from this table too.

Names are the scenario file's `table.key`, as cosim/export/interface.py names the controller
FMU's parameters (`controller.gain_x_per_s`, `avoidance.margin_m`, ...), with the kinds as
integers (the C enums: REFERENCE_KINDS, CONTROLLER_KINDS, OBSTACLE_KINDS). Obstacles are
numbered from 0, as the sensor's ids: `obstacle_count`, then per obstacle i `obstacle[i].kind`,
a circle's `obstacle[i].center_x`, `obstacle[i].center_y`, `obstacle[i].radius`, a polygon's
`obstacle[i].vertex_count` and `obstacle[i].vertex[j].x`, `obstacle[i].vertex[j].y`, up to
MAX_OBSTACLES obstacles of MAX_VERTICES vertices. A setting's C field is the same path in
ControllersConfig.

It reads a scenario by its attributes and imports nothing of cosim.loop, which sits above.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from controllers.references import REFERENCES
from cosim.errors import ScenarioError

MAX_OBSTACLES = 16  # CONTROLLERS_MAX_OBSTACLES
MAX_VERTICES = 32  # CONTROLLERS_MAX_VERTICES
REFERENCE_KINDS = {"R1": 0, "line": 1, "lane_change": 2}
CONTROLLER_KINDS = {"heol": 0, "mfpc": 1, "pure_pursuit": 2}
OBSTACLE_KINDS = {"circle": 0, "polygon": 1}
MODES = ("tracking", "bypass_left", "bypass_right", "rejoin")  # the planner's mode, by its integer


@dataclass(frozen=True)
class Setting:
    name: str  # the parameter's name
    unit: str  # "" for a kind or a switch
    type: str  # "Real", "Integer" or "Boolean"
    field: str  # its path in ControllersConfig
    read: Callable  # scenario -> its value, or None where the scenario has none (the C default stays)


def _attribute(table: str, key: str):
    return lambda scenario: getattr(getattr(scenario, table), key, None)


def _reference_kind(scenario) -> int:
    names = {cls: name for name, cls in REFERENCES.items()}
    return REFERENCE_KINDS[names[type(scenario.reference)]]


def _controller_kind(scenario) -> int:
    kind = scenario.controller.kind
    if kind not in CONTROLLER_KINDS:
        raise ScenarioError(f"controller.kind = {kind!r}: the C controllers have {', '.join(CONTROLLER_KINDS)}")
    return CONTROLLER_KINDS[kind]


def _obstacle(i: int, read: Callable):
    def get(scenario):
        return read(scenario.obstacles[i]) if i < len(scenario.obstacles) else None
    return get


def _circle(value: Callable):
    return lambda obstacle: value(obstacle) if obstacle.kind == "circle" else None


def _vertex(j: int, axis: int):
    def get(obstacle):
        if obstacle.kind != "polygon" or j >= len(obstacle.vertices_m):
            return None
        return obstacle.vertices_m[j][axis]
    return get


def _table() -> list[Setting]:
    rows = [Setting("simulation.step_s", "s", "Real", "simulation.step_s", _attribute("simulation", "step_s")),
            Setting("reference.kind", "", "Integer", "reference.kind", _reference_kind)]
    for key, unit in (("speed_m_per_s", "m/s"), ("amplitude_m", "m"), ("period_s", "s"), ("y_m", "m"),
                      ("height_m", "m"), ("duration_s", "s")):
        rows.append(Setting(f"reference.{key}", unit, "Real", f"reference.{key}", _attribute("reference", key)))
    rows.append(Setting("controller.kind", "", "Integer", "controller.kind", _controller_kind))
    for key, unit in (("gain_x_per_s", "1/s"), ("gain_y_per_s", "1/s"), ("window_s", "s"), ("alpha_x", "1"),
                      ("alpha_y", "1"), ("horizon_s", "s"), ("weight_q", "1"), ("weight_r", "1"),
                      ("u2_limit_rad", "rad"), ("u1_min_m_per_s", "m/s"), ("lookahead_s", "s")):
        rows.append(Setting(f"controller.{key}", unit, "Real", f"controller.{key}", _attribute("controller", key)))
    for key in ("sensing_range_m", "margin_m", "lead_m"):
        rows.append(Setting(f"avoidance.{key}", "m", "Real", f"avoidance.{key}", _attribute("avoidance", key)))
    rows.append(Setting("synchronisation.enabled", "", "Boolean", "synchronisation.enabled",
                        _attribute("synchronisation", "enabled")))
    rows.append(Setting("synchronisation.threshold_m", "m", "Real", "synchronisation.threshold_m",
                        _attribute("synchronisation", "threshold_m")))
    rows.append(Setting("synchronisation.window_s", "s", "Real", "synchronisation.window_s",
                        _attribute("synchronisation", "window_s")))
    rows.append(Setting("obstacle_count", "", "Integer", "obstacle_count", lambda scenario: len(scenario.obstacles)))
    for i in range(MAX_OBSTACLES):
        at = f"obstacle[{i}]"
        rows.append(Setting(f"{at}.kind", "", "Integer", f"{at}.kind",
                            _obstacle(i, lambda o: OBSTACLE_KINDS[o.kind])))
        rows.append(Setting(f"{at}.center_x", "m", "Real", f"{at}.center_x", _obstacle(i, _circle(lambda o: o.center_m[0]))))
        rows.append(Setting(f"{at}.center_y", "m", "Real", f"{at}.center_y", _obstacle(i, _circle(lambda o: o.center_m[1]))))
        rows.append(Setting(f"{at}.radius", "m", "Real", f"{at}.radius", _obstacle(i, _circle(lambda o: o.radius_m))))
        rows.append(Setting(f"{at}.vertex_count", "", "Integer", f"{at}.vertex_count",
                            _obstacle(i, lambda o: len(o.vertices_m) if o.kind == "polygon" else None)))
        for j in range(MAX_VERTICES):
            for axis, name in enumerate("xy"):
                rows.append(Setting(f"{at}.vertex[{j}].{name}", "m", "Real", f"{at}.vertex[{j}].{name}",
                                    _obstacle(i, _vertex(j, axis))))
    return rows


SETTINGS: list[Setting] = _table()
BY_NAME = {s.name: s for s in SETTINGS}
# the settings of obstacle i (a scenario with fewer obstacles gives none of them)
_GENERAL = [s for s in SETTINGS if not s.name.startswith("obstacle[")]
_OBSTACLE = [[s for s in SETTINGS if s.name.startswith(f"obstacle[{i}].")] for i in range(MAX_OBSTACLES)]


def values(scenario) -> dict[str, float | int | bool]:
    """The settings that the scenario gives, by name (the others keep the C defaults)."""
    found = {}
    for setting in [*_GENERAL, *(s for group in _OBSTACLE[:len(scenario.obstacles)] for s in group)]:
        value = setting.read(scenario)
        if value is not None:
            found[setting.name] = value
    return found
