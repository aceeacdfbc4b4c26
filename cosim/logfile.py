"""Reading a run's MCAP log back: signals as columns, metadata and attachments."""

from __future__ import annotations

from pathlib import Path
from struct import error as struct_error

import numpy as np
import orjson
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Attachment, Channel, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer
from zstandard import ZstdError as zstd_error

from cosim.errors import LogError
from cosim.recorder import Log


def _columns(messages: list[dict]) -> dict[str, object]:
    columns = {}
    for name in messages[0]:
        values = [m.get(name) for m in messages]
        if any(isinstance(v, str) for v in values):
            columns[name] = values
        else:
            columns[name] = np.array([np.nan if v is None else v for v in values], dtype=float)
    return columns


def _open_indexed(path: Path, stream):
    """The indexed reader of a finished MCAP file, or a LogError that says what is wrong."""
    head = stream.read(8)
    stream.seek(0)
    if head != b"\x89MCAP0\r\n":
        raise LogError(f"{path}: not an MCAP file")
    reader = make_reader(stream)
    try:
        summary = reader.get_summary()
    except (McapError, ValueError, EOFError, struct_error):
        summary = None
    if summary is None:
        raise LogError(f"{path}: the file is truncated or was not finished (no summary); "
                       f"run `cosim recover {path} RECOVERED.mcap` and use the recovered file")
    return reader


def read_log(path: str | Path) -> Log:
    path = Path(path)
    log = Log()
    rows: dict[str, list[dict]] = {}
    times: dict[str, list[int]] = {}
    try:
        stream = open(path, "rb")
    except OSError as error:
        raise LogError(f"{path}: cannot be read: {error.strerror or error}") from None
    with stream:
        reader = _open_indexed(path, stream)
        for schema, channel, message in reader.iter_messages(log_time_order=True):
            if schema is not None and schema.name.startswith("foxglove."):
                log.scene.setdefault(channel.topic, []).append(orjson.loads(message.data))
            else:
                rows.setdefault(channel.topic, []).append(orjson.loads(message.data))
            times.setdefault(channel.topic, []).append(message.log_time)
        for record in reader.iter_metadata():
            log.metadata[record.name] = dict(record.metadata)
        for attachment in reader.iter_attachments():
            log.attachments[attachment.name] = bytes(attachment.data)
    for topic, messages in rows.items():
        log.signals[topic] = _columns(messages)
    log.log_times = {topic: np.array(values, dtype=np.int64) for topic, values in times.items()}
    return log


def complete_records(path: str | Path) -> list:
    """Every complete record of a possibly truncated MCAP file, in file order (the messages of
    every complete chunk included); reading stops at the first incomplete record."""
    records = []
    with open(path, "rb") as stream:
        try:
            for record in StreamReader(stream, skip_magic=False).records:
                records.append(record)
        except (McapError, ValueError, EOFError, struct_error, zstd_error):
            pass  # the cut
    return records


def recover(broken: str | Path, out: str | Path) -> int:
    """Write `out`, a finished, indexed MCAP file holding every complete record of `broken`
    (schemas, channels, messages, metadata, attachments); returns the number of messages."""
    records = complete_records(broken)
    if not records:
        raise LogError(f"{broken}: no MCAP record could be read from it")
    schemas = {r.id: r for r in records if isinstance(r, Schema)}
    channels = {r.id: r for r in records if isinstance(r, Channel)}
    count = 0
    with open(out, "wb") as stream:
        writer = Writer(stream, compression=CompressionType.ZSTD)
        writer.start(profile="", library="dubins-cosim recover")
        schema_ids, channel_ids = {}, {}
        for record in records:
            if isinstance(record, Metadata):
                writer.add_metadata(record.name, dict(record.metadata))
            elif isinstance(record, Attachment):
                writer.add_attachment(create_time=record.create_time, log_time=record.log_time, name=record.name,
                                      media_type=record.media_type, data=record.data)
            elif isinstance(record, Message) and record.channel_id in channels:
                channel = channels[record.channel_id]
                if channel.id not in channel_ids:
                    schema = schemas.get(channel.schema_id)
                    if schema is not None and schema.id not in schema_ids:
                        schema_ids[schema.id] = writer.register_schema(schema.name, schema.encoding, schema.data)
                    channel_ids[channel.id] = writer.register_channel(
                        channel.topic, channel.message_encoding, schema_ids.get(channel.schema_id, 0),
                        dict(channel.metadata))
                writer.add_message(channel_ids[channel.id], log_time=record.log_time, data=record.data,
                                   publish_time=record.publish_time, sequence=record.sequence)
                count += 1
        writer.finish()
    return count
