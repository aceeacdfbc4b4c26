"""A run's signals in memory (Log), and the observer that records them (SignalRecorder):
metrics and figures without reading a file back."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class Log:
    """Signals by topic then field (numeric fields as float arrays, strings as lists), log times
    in ns by topic, metadata records by name, attachments by name; the messages of the
    Foxglove scene topics (schemas named foxglove.*), which are not flat, as decoded lists."""

    signals: dict[str, dict[str, object]] = field(default_factory=dict)
    scene: dict[str, list[dict]] = field(default_factory=dict)
    log_times: dict[str, np.ndarray] = field(default_factory=dict)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    attachments: dict[str, bytes] = field(default_factory=dict)

    def __getitem__(self, topic: str) -> dict[str, object]:
        return self.signals[topic]


class SignalRecorder:
    """Records each block's signals at every step; `log` is the run as read_log would give it
    (signals and log times; metadata as given)."""

    def __init__(self, metadata: dict[str, dict[str, str]]):
        self.log = Log(metadata=dict(metadata))
        self._rows: dict[str, list[list]] = {}
        self._names: dict[str, list[str]] = {}

    def start(self, execution) -> None:
        self.step_ns = round(execution.step_size * 1e9)
        self._rows = {block.name: [] for block in execution.blocks}

    def observe(self, k: int, t: float, signals) -> None:
        if k == 0:
            self._names = {name: list(record) for name, record in signals.items()}
        for name, rows in self._rows.items():
            rows.append(list(signals[name].values()))

    def stop(self, error: str | None) -> None:
        for name, rows in self._rows.items():
            names = self._names.get(name, [])
            columns = {signal: np.array([], dtype=float) for signal in names}
            # a signal keeps its type for the whole run: strings (modes, detections) or numbers
            for signal, values in zip(names, zip(*rows)):
                columns[signal] = list(values) if isinstance(values[0], str) else np.array(values, dtype=float)
            self.log.signals[f"/{name}"] = columns
            self.log.log_times[f"/{name}"] = np.arange(len(rows), dtype=np.int64) * self.step_ns
