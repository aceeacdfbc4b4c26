"""A run's signals in memory (Log), and the observer that records them (SignalRecorder):
metrics and figures without reading a file back."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class Log:
    """Signals by topic then field (numeric fields as float arrays, strings as lists), log times
    in ns by topic, metadata records by name, attachments by name; the messages of the
    Foxglove scene topics (schemas named foxglove.*), which are not flat, as decoded lists; the
    JSON Schema of each channel that has one, by topic (read_log's; a recorder's log has none)."""

    signals: dict[str, dict[str, object]] = field(default_factory=dict)
    scene: dict[str, list[dict]] = field(default_factory=dict)
    log_times: dict[str, np.ndarray] = field(default_factory=dict)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    attachments: dict[str, bytes] = field(default_factory=dict)
    schemas: dict[str, dict] = field(default_factory=dict)

    def __getitem__(self, topic: str) -> dict[str, object]:
        return self.signals[topic]


class SignalRecorder:
    """Records each block's signals at every step; `log` is the run as read_log would give it
    (signals and log times; metadata as given).

    Each step appends a block's values, in its record's order, to one flat list per block (the
    cheapest thing a step can do: measured against a list per step and against per-kind
    itemgetters); stop() cuts the lists into columns."""

    def __init__(self, metadata: dict[str, dict[str, str]]):
        self.log = Log(metadata=dict(metadata))
        self._values: dict[str, list] = {}
        self._names: dict[str, list[str]] = {}

    def start(self, execution) -> None:
        self.step_ns = round(execution.step_size * 1e9)
        self._values = {block.name: [] for block in execution.blocks}

    def observe(self, k: int, t: float, signals) -> None:
        if k == 0:
            self._names = {name: list(record) for name, record in signals.items()}
        for name, values in self._values.items():
            values.extend(signals[name].values())

    def stop(self, error: str | None) -> None:
        for name, values in self._values.items():
            names = self._names.get(name, [])
            steps = len(values) // len(names) if names else 0
            columns = {}
            for i, signal in enumerate(names):
                column = values[i::len(names)]
                # a signal keeps its type for the whole run: strings (modes, detections) or numbers
                columns[signal] = column if isinstance(column[0], str) else np.array(column, dtype=float)
            self.log.signals[f"/{name}"] = columns
            self.log.log_times[f"/{name}"] = np.arange(steps, dtype=np.int64) * self.step_ns
