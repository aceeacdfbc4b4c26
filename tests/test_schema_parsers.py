"""Every schema record the project writes parses with a Foxglove-family viewer's JSON-schema
parser (tests/foxglove_parser.py) into the fields its messages have: scenario logs, SSP logs
and the live server (tests/test_live.py runs the last)."""

from __future__ import annotations

import pytest
from mcap.reader import make_reader

from foxglove_parser import parse_schemas
from scenario_runs import run_scenario

FLOAT, STRING = "float64", "string"


def schema_records(path) -> dict[str, tuple[str, str]]:
    """topic -> (schema name, schema text) of a log."""
    with open(path, "rb") as stream:
        summary = make_reader(stream).get_summary()
    return {c.topic: (summary.schemas[c.schema_id].name, summary.schemas[c.schema_id].data.decode())
            for c in summary.channels.values()}


def root_fields(result: dict, name: str) -> dict[str, str]:
    """The top-level fields the parser found, name -> type."""
    assert "error" not in result, result
    return {d["name"]: d["type"] for d in result["datatypes"][name] if not d.get("isConstant")}


def check_log(path, log) -> None:
    """Each block channel yields exactly its message fields, numbers as float64 and strings as
    strings; each foxglove.* channel yields its nested message types."""
    records = schema_records(path)
    results = dict(zip(records, parse_schemas(list(records.values()))))
    for topic, (name, _) in records.items():
        fields = root_fields(results[topic], name)
        if name.startswith("foxglove."):
            continue
        columns = log.signals[topic]
        assert list(fields) == list(columns), topic
        for field, column in columns.items():
            assert fields[field] == (STRING if isinstance(column, list) else FLOAT), (topic, field)


def test_the_parser_rejects_what_the_viewer_rejected():
    """The harness can fail: the two schema forms that Foxglove Studio 1.48 refused."""
    nullable_list = '{"type": "object", "properties": {"t": {"type": ["number", "null"]}}}'
    stub = '{"title": "foxglove.SceneUpdate", "description": "stub", "type": "object"}'
    good = '{"type": "object", "properties": {"t": {"type": "number", "nullable": true}}}'
    bad, empty, fine = parse_schemas([("dubins.plant", nullable_list), ("foxglove.SceneUpdate", stub), ("x", good)])
    assert bad["error"] == 'Unsupported type ["number","null"] for t'
    assert "Cannot convert undefined or null to object" in empty["error"]
    assert root_fields(fine, "x") == {"t": FLOAT}


@pytest.mark.parametrize("name", ["heol_nominal", "mfpc_perturbed", "sync_on"])
def test_every_schema_record_of_a_scenario_log_parses_into_its_fields(tmp_path, fmus, name):
    log, _ = run_scenario(tmp_path, name, fmus)
    check_log(tmp_path / f"{name}.mcap", log)
    records = schema_records(tmp_path / f"{name}.mcap")
    results = dict(zip(records, parse_schemas(list(records.values()))))
    assert root_fields(results["/tf"], "foxglove.FrameTransform") == {
        "timestamp": "foxglove.FrameTransform.timestamp", "parent_frame_id": STRING, "child_frame_id": STRING,
        "translation": "foxglove.FrameTransform.translation", "rotation": "foxglove.FrameTransform.rotation"}
    for topic in ("/scene/static", "/scene/obstacles", "/scene/bypass", "/scene/trail"):
        assert root_fields(results[topic], "foxglove.SceneUpdate") == {
            "deletions": "foxglove.SceneUpdate.deletions", "entities": "foxglove.SceneUpdate.entities"}


def test_every_schema_record_of_an_ssp_log_parses_into_its_fields(tmp_path, exported):
    from cosim.log.logfile import read_log
    from cosim.ssp.run import run_ssp

    out = tmp_path / "system.mcap"
    run_ssp(exported("heol_nominal") / "heol_nominal.ssp", out)
    check_log(out, read_log(out))
