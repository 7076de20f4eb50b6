"""ROS-free reader API for the project's MCAP bags (profile ros2, ros2msg schemas, cdr).

``messages(path)`` yields :class:`BagMessage` with the decoded message (mcap-ros2-support's
dynamic CDR decoder, driven by the schema in the file: no ROS needed), the raw CDR bytes and the
log time in nanoseconds. ``summary(path)`` counts messages per topic. A file whose writer was
killed (no footer) is read up to its last complete record.
"""
from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from typing import Iterator

from mcap.exceptions import McapError
from mcap.stream_reader import StreamReader
from mcap.records import Channel, Message, Schema
from mcap_ros2.decoder import DecoderFactory


@dataclass
class BagMessage:
    topic: str
    datatype: str
    log_time: int       # ns
    publish_time: int   # ns
    data: bytes         # CDR
    message: object     # decoded (dynamic) message, or None when decode=False
    channel_metadata: dict


def _records(path):
    with open(path, "rb") as f:
        reader = StreamReader(f, skip_magic=False, emit_chunks=False)
        try:
            yield from reader.records
        except (McapError, EOFError, ValueError, AssertionError):
            return  # truncated file: stop at the last complete record


def messages(path, topics=None, decode=True) -> Iterator[BagMessage]:
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    decoders = {}
    factory = DecoderFactory()
    for rec in _records(path):
        if isinstance(rec, Schema):
            schemas[rec.id] = rec
        elif isinstance(rec, Channel):
            channels[rec.id] = rec
        elif isinstance(rec, Message):
            ch = channels.get(rec.channel_id)
            if ch is None or (topics is not None and ch.topic not in topics):
                continue
            sc = schemas.get(ch.schema_id)
            msg = None
            if decode and sc is not None:
                dec = decoders.get(sc.id)
                if dec is None:
                    dec = decoders[sc.id] = factory.decoder_for(ch.message_encoding, sc)
                msg = dec(rec.data)
            yield BagMessage(ch.topic, sc.name if sc else "", rec.log_time, rec.publish_time,
                             bytes(rec.data), msg, dict(ch.metadata))


def summary(path) -> dict:
    counts = Counter()
    types = {}
    first = last = None
    for m in messages(path, decode=False):
        counts[m.topic] += 1
        types[m.topic] = m.datatype
        first = m.log_time if first is None else min(first, m.log_time)
        last = m.log_time if last is None else max(last, m.log_time)
    return {"topics": {t: {"type": types[t], "count": n} for t, n in counts.items()},
            "messages": sum(counts.values()),
            "duration": (last - first) * 1e-9 if first is not None else 0.0}
