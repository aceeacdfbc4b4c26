"""A helper for users' own tests: compare a run's log with a golden log.

    from cosim.analysis.testing import assert_log_matches

    def test_my_controller_did_not_move(tmp_path):
        ...  # run a scenario into tmp_path / "new.mcap"
        assert_log_matches(tmp_path / "new.mcap", "logs/golden/my_case.mcap",
                           tolerances={"/controller.u2": 1e-6})

The assertion message is the compare report: structural differences, the first divergence
(time, topic.field, golden value, new value, tolerance) and the max error of every signal.
"""

from __future__ import annotations

from pathlib import Path

from cosim.analysis.compare import DEFAULT_ATOL, DEFAULT_RTOL, compare, format_report
from cosim.log.logfile import read_log


def assert_log_matches(new: str | Path, golden: str | Path, tolerances: dict[str, float] | None = None,
                       rtol: float = DEFAULT_RTOL, atol: float = DEFAULT_ATOL) -> None:
    """Raise AssertionError unless `new` matches `golden` within the tolerances
    ({"/topic.field": absolute tolerance}; else atol + rtol |golden|)."""
    report = compare(read_log(new), read_log(golden), rtol=rtol, atol=atol,
                     tolerances={"/" + k.lstrip("/"): v for k, v in (tolerances or {}).items()})
    if not report.ok:
        raise AssertionError(format_report(report, str(new), str(golden)))


# What a log says of its run, record by record: every schema, channel, message, metadata record
# and attachment, in file order. Not in it: the `versions` metadata record and the writing
# library's name in the header (versions of the environment, not behaviour), and the chunks,
# indexes and summary section (how the records are packed and indexed, which follows the
# writing library and the compressor).
VERSION_RECORDS = ("versions",)


def log_records(path: str | Path) -> list[tuple]:
    """The records of a log that say what its run did (see VERSION_RECORDS), each as a tuple of
    its kind and its fields, bytes as bytes."""
    from mcap.records import Attachment, Channel, DataEnd, Header, Message, Metadata, Schema

    from cosim.log.logfile import salvage

    records, skipped = salvage(path)
    if skipped:
        raise AssertionError(f"{path}: damaged at byte {skipped[0][0]}: {skipped[0][2]}")
    kept = []
    for r in records:
        if isinstance(r, DataEnd):
            break  # the summary repeats schemas and channels: the data section is the run
        if isinstance(r, Header):
            kept.append(("header", r.profile))
        elif isinstance(r, Schema):
            kept.append(("schema", r.id, r.name, r.encoding, bytes(r.data)))
        elif isinstance(r, Channel):
            kept.append(("channel", r.id, r.topic, r.message_encoding, r.schema_id, sorted(r.metadata.items())))
        elif isinstance(r, Message):
            kept.append(("message", r.channel_id, r.sequence, r.log_time, r.publish_time, bytes(r.data)))
        elif isinstance(r, Metadata) and r.name not in VERSION_RECORDS:
            kept.append(("metadata", r.name, sorted(r.metadata.items())))
        elif isinstance(r, Attachment):
            kept.append(("attachment", r.name, r.media_type, r.log_time, r.create_time, bytes(r.data)))
    return kept


def record_differences(new: str | Path, golden: str | Path) -> list[str]:
    """How the records of `new` differ from those of `golden` (log_records), one line each:
    empty when they are the same, byte for byte."""
    a, b = log_records(new), log_records(golden)
    problems = []
    if len(a) != len(b):
        problems.append(f"{len(a)} records, golden {len(b)}")
    for i, (x, y) in enumerate(zip(a, b)):
        if x != y:
            what = f"{y[0]} {y[1]!r}" if y[0] != "message" else f"message of channel {y[1]} at log time {y[3]} ns"
            problems.append(f"record {i} ({what}) differs")
            break
    return problems
