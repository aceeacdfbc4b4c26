"""The obstacle sensor block: knows the world's obstacles, reports those it has seen."""

from __future__ import annotations

import json
from dataclasses import asdict

INPUTS = {"x_meas": "m", "y_meas": "m"}
OUTPUTS = {"n_detected": "1", "detected": ""}


class ObstacleSensor:
    """An obstacle is detected once the distance from the MEASURED position to its boundary
    falls to the sensing range; it stays detected. `detected` is a JSON list of the detected
    obstacles, each with its index `id` in the world, in the order of detection."""

    inputs = INPUTS
    outputs = OUTPUTS

    def __init__(self, obstacles, sensing_range_m: float, name: str = "sensor"):
        self.name = name
        self.obstacles = list(obstacles)
        self.sensing_range = sensing_range_m
        self._unseen = list(range(len(self.obstacles)))
        self._seen: list[dict] = []
        self._report = "[]"

    def step(self, k: int, t: float, inputs) -> dict:
        if self._unseen:
            position = (inputs["x_meas"], inputs["y_meas"])
            newly = [i for i in self._unseen if self.obstacles[i].distance(position) <= self.sensing_range]
            if newly:
                self._seen += [{"id": i, **asdict(self.obstacles[i])} for i in newly]
                self._unseen = [i for i in self._unseen if i not in newly]
                self._report = json.dumps(self._seen)
        return {"n_detected": float(len(self._seen)), "detected": self._report}
