"""Logs made from a log under test, to calibrate the viewer harness against: the same messages
with other Schema records, the same log without its 3D scene, and an empty log of the same span.

- rewrite_schemas(source, target, form): only the Schema records change, in one of two forms:
  - "published": numeric fields declared `{"type": "number"}`, and each `foxglove.*` schema
    replaced by Foxglove's published JSON Schema of that type (@foxglove/schemas 2.1.0, the npm
    package installed in tests/viewer/node_modules);
  - "stub": numeric fields declared `{"type": ["number", "null"]}`, and each `foxglove.*` schema
    a stub `{"title", "description", "type": "object"}` (the form of the project's logs before
    their schemas were fixed).
  A numeric field is a property whose "type" is "number" or a list holding "number".
- without_scene(source, target): the channels of the 3D scene left out (those with a
  `foxglove.*` schema other than the frame transforms): a 3D panel shows its grid and frames.
- empty_like(source, target): one channel of no panel's, `/calibration`, with a message at
  the first and at the last log time of the source: every panel drawn empty, on the same time
  axis.

Copies go record by record in file order, one chunk of the copy per chunk of the source:
channels, messages (same bytes, times and sequence numbers), metadata and attachments as they are.
"""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

from mcap.reader import make_reader
from mcap.records import Attachment, Channel, Chunk, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.writer import CompressionType, Writer

from .packages import install

HERE = Path(__file__).parent
SCHEMAS_JS = HERE / "node_modules" / "@foxglove" / "schemas" / "jsonschema.js"
FORMS = ("published", "stub")
FRAME_SCHEMAS = ("foxglove.FrameTransform", "foxglove.FrameTransforms")


def published_schemas() -> dict[str, dict]:
    """Foxglove's published JSON Schemas by schema name ("foxglove.SceneUpdate": {...})."""
    node = shutil.which("node")
    assert node, "the calibration logs need Node.js: apt-get install nodejs npm"
    problem = install()  # (the viewer's npm packages, installed on first use)
    assert problem is None, problem
    script = f"const s = require({json.dumps(str(SCHEMAS_JS))}); console.log(JSON.stringify(s));"
    dumped = subprocess.run([node, "-e", script], capture_output=True, text=True, check=True).stdout
    return {f"foxglove.{name}": schema for name, schema in json.loads(dumped).items()}


def rewrite_schemas(source: Path, target: Path, form: str) -> Path:
    """Copy the log `source` to `target` with its Schema records in `form` ("published" or "stub")."""
    assert form in FORMS, form
    published = published_schemas() if form == "published" else {}
    return _copy(source, target, lambda schema: _rewritten(schema, form, published), lambda schema: True)


def without_scene(source: Path, target: Path) -> Path:
    """Copy the log without the channels of its 3D scene."""
    return _copy(source, target, lambda schema: schema.data,
                 lambda schema: not schema.name.startswith("foxglove.") or schema.name in FRAME_SCHEMAS)


def empty_like(source: Path, target: Path) -> Path:
    """A log of the same time span as `source` with no channel that a panel shows."""
    with open(source, "rb") as stream:
        statistics = make_reader(stream).get_summary().statistics
    schema = {"title": "calibration", "type": "object", "properties": {"t": {"type": "number"}}}
    with open(target, "wb") as out:
        writer = Writer(out, compression=CompressionType.ZSTD)
        writer.start()
        channel = writer.register_channel("/calibration", "json",
                                          writer.register_schema("calibration", "jsonschema", json.dumps(schema).encode()))
        for log_time in (statistics.message_start_time, statistics.message_end_time):
            writer.add_message(channel, log_time, json.dumps({"t": log_time / 1e9}).encode(), log_time)
        writer.finish()
    return target


def _copy(source: Path, target: Path, schema_data, keep) -> Path:
    """Copy the log record by record; schema_data(schema) gives a Schema record's new data,
    keep(schema) says whether the channels of that schema are copied."""
    with open(source, "rb") as stream, open(target, "wb") as out:
        writer = Writer(out, compression=CompressionType.ZSTD)
        schemas, ids = {}, {}  # source schema id -> Schema; (kind, source id) -> id in the copy
        for record in StreamReader(stream, emit_chunks=True).records:
            if isinstance(record, Header):
                writer.start(profile=record.profile, library=record.library)
            elif isinstance(record, Chunk):
                for inner in breakup_chunk(record, validate_crc=True):
                    _copy_record(writer, inner, schemas, ids, schema_data, keep)
                writer.flush()
            else:
                _copy_record(writer, record, schemas, ids, schema_data, keep)
        writer.finish()
    return target


def _copy_record(writer: Writer, record, schemas: dict, ids: dict, schema_data, keep) -> None:
    """Write one record of the source; the summary and the indexes are the writer's own."""
    if isinstance(record, Schema) and record.id not in schemas:
        schemas[record.id] = record
        if keep(record):
            ids["schema", record.id] = writer.register_schema(record.name, record.encoding, schema_data(record))
    elif isinstance(record, Channel) and ("channel", record.id) not in ids:
        if ("schema", record.schema_id) in ids:
            ids["channel", record.id] = writer.register_channel(record.topic, record.message_encoding,
                                                                ids["schema", record.schema_id], dict(record.metadata))
    elif isinstance(record, Message):
        if ("channel", record.channel_id) in ids:
            writer.add_message(ids["channel", record.channel_id], record.log_time, record.data, record.publish_time,
                               record.sequence)
    elif isinstance(record, Metadata):
        writer.add_metadata(record.name, dict(record.metadata))
    elif isinstance(record, Attachment):
        writer.add_attachment(record.create_time, record.log_time, record.name, record.media_type, record.data)


def _rewritten(schema: Schema, form: str, published: dict[str, dict]) -> bytes:
    declared = json.loads(schema.data)
    if schema.name.startswith("foxglove."):
        if form == "published":
            assert schema.name in published, f"{schema.name} is not one of Foxglove's published schemas"
            return json.dumps(published[schema.name]).encode()
        stub = {"title": schema.name, "description": declared.get("description", schema.name), "type": "object"}
        return json.dumps(stub).encode()
    if not isinstance(declared.get("properties"), dict):
        return schema.data
    numeric = "number" if form == "published" else ["number", "null"]
    properties = {}
    for field, spec in declared["properties"].items():
        kind = spec.get("type") if isinstance(spec, dict) else None
        if kind == "number" or (isinstance(kind, list) and "number" in kind):
            spec = {**spec, "type": numeric}
        properties[field] = spec
    return json.dumps({**declared, "properties": properties}).encode()
