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
