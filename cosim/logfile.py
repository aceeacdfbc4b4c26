"""Reading a run's MCAP log back: signals as columns, metadata and attachments."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from mcap.reader import make_reader


@dataclass
class Log:
    """Signals by topic then field (numeric fields as float arrays, strings as lists), log times
    in ns by topic, metadata records by name, attachments by name."""

    signals: dict[str, dict[str, object]] = field(default_factory=dict)
    log_times: dict[str, np.ndarray] = field(default_factory=dict)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    attachments: dict[str, bytes] = field(default_factory=dict)

    def __getitem__(self, topic: str) -> dict[str, object]:
        return self.signals[topic]


def _columns(messages: list[dict]) -> dict[str, object]:
    columns = {}
    for name in messages[0]:
        values = [m.get(name) for m in messages]
        if any(isinstance(v, str) for v in values):
            columns[name] = values
        else:
            columns[name] = np.array([np.nan if v is None else v for v in values], dtype=float)
    return columns


def read_log(path: str | Path) -> Log:
    log = Log()
    rows: dict[str, list[dict]] = {}
    times: dict[str, list[int]] = {}
    with open(path, "rb") as stream:
        reader = make_reader(stream)
        for _, channel, message in reader.iter_messages(log_time_order=True):
            rows.setdefault(channel.topic, []).append(json.loads(message.data))
            times.setdefault(channel.topic, []).append(message.log_time)
        for record in reader.iter_metadata():
            log.metadata[record.name] = dict(record.metadata)
        for attachment in reader.iter_attachments():
            log.attachments[attachment.name] = bytes(attachment.data)
    for topic, messages in rows.items():
        log.signals[topic] = _columns(messages)
        log.log_times[topic] = np.array(times[topic], dtype=np.int64)
    return log
