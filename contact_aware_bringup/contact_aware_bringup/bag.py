"""ROS-free reader API for the project's bags: rosbag2 bag directories with one MCAP file.

A bag is a directory as ``ros2 bag record -o <dir>`` writes it: ``<dir>/<dir>_0.mcap`` (profile
ros2, ros2msg schemas, cdr payloads) and ``<dir>/metadata.yaml`` (rosbag2 metadata, format
version 9 of Jazzy), so ``ros2 bag info``, ``ros2 bag play`` and rosbags' readers open it, and
``ros2 bag reindex`` (or :func:`reindex` here, ``python -m contact_aware_bringup.bag reindex
<dir>``) rebuilds a lost ``metadata.yaml`` from the file.

``messages(path)`` yields :class:`BagMessage` with the decoded message (mcap-ros2-support's
dynamic CDR decoder, driven by the schema in the file: no ROS needed), the raw CDR bytes and the
log time in nanoseconds; ``path`` is a bag directory or an MCAP file. ``summary(path)`` counts
messages per topic. A file whose writer was killed (no footer) is read up to its last complete
record.
"""
from __future__ import annotations

import re
import sys
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Iterator

import yaml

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


METADATA = "metadata.yaml"
METADATA_VERSION = 9  # rosbag2's metadata.yaml format in Jazzy
ROS_DISTRO = "jazzy"
_STORAGE_FILE = re.compile(r".+_(\d+)\.mcap$")  # the names ros2 bag reindex recognises


class BagError(ValueError):
    """A path is not a readable bag: the message says what is missing."""


def storage_file_name(bag_dir) -> str:
    """The MCAP file of a one-file bag directory, named as ros2 bag record names it."""
    return f"{Path(bag_dir).name}_0.mcap"


def bag_file(path) -> Path:
    """The MCAP file of ``path``: the path itself if it is a file; in a bag directory the file
    its ``metadata.yaml`` names, or, without metadata (a killed recorder, or a run directory of
    an older version with ``run.mcap``), its one MCAP file."""
    p = Path(path)
    if p.is_file():
        return p
    if not p.is_dir():
        raise BagError(f"no bag at {p}")
    meta = p / METADATA
    if meta.is_file():
        files = ((yaml.safe_load(meta.read_text()) or {}).get("rosbag2_bagfile_information") or {}).get(
            "relative_file_paths") or []
        if len(files) != 1:
            raise BagError(f"{meta}: expected one storage file, got {files}")
        return p / files[0]
    found = [f for f in p.iterdir() if _STORAGE_FILE.match(f.name)] or list(p.glob("*.mcap"))
    if len(found) != 1:
        raise BagError(f"{p} is not a bag directory: no {METADATA} and {len(found)} MCAP files")
    return found[0]


def run_scene_file(run_dir) -> str:
    """The scene of a run directory (the demo's or a trial's, its bag inside or beside it): the
    ``scene.yaml`` the run wrote (in the directory or its parent), else the scene its
    ``summary.json`` names, else the default scene."""
    import json

    run_dir = Path(run_dir)
    for d in (run_dir, run_dir.parent):
        if (d / "scene.yaml").exists():
            return str(d / "scene.yaml")
    summary = run_dir / "summary.json"
    return json.loads(summary.read_text()).get("scene", "stowing") if summary.exists() else "stowing"


def holds_bag(path) -> bool:
    """Whether ``path`` is an MCAP file or a directory that holds a bag (its metadata, or a
    storage file named ``<name>_<n>.mcap``)."""
    p = Path(path)
    if p.is_file():
        return True
    return p.is_dir() and ((p / METADATA).exists() or any(_STORAGE_FILE.match(f.name) or f.suffix == ".mcap"
                                                          for f in p.iterdir()))


def metadata(file_name: str, topics: list[dict], start_ns: int, end_ns: int) -> dict:
    """rosbag2 metadata (version 9) of a one-file MCAP bag. ``topics``: dicts with ``name``,
    ``type`` (``pkg/msg/Type``), ``count``, ``qos`` (a list of profiles as in
    :func:`qos_profile_dict`) and ``type_hash`` (RIHS01, or '')."""
    total = sum(t["count"] for t in topics)
    duration = max(0, end_ns - start_ns) if total else 0
    start = start_ns if total else 0
    return {"rosbag2_bagfile_information": {
        "version": METADATA_VERSION,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": duration},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": total,
        "topics_with_message_count": [
            {"topic_metadata": {"name": t["name"], "type": t["type"], "serialization_format": "cdr",
                                "offered_qos_profiles": t["qos"], "type_description_hash": t["type_hash"]},
             "message_count": t["count"]} for t in topics],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [file_name],
        "files": [{"path": file_name, "starting_time": {"nanoseconds_since_epoch": start},
                   "duration": {"nanoseconds": duration}, "message_count": total}],
        "custom_data": {},
        "ros_distro": ROS_DISTRO,
    }}


def write_metadata(bag_dir, meta: dict) -> Path:
    out = Path(bag_dir) / METADATA
    tmp = out.with_suffix(".yaml.tmp")
    tmp.write_text(yaml.safe_dump(meta, sort_keys=False))
    tmp.replace(out)
    return out


_QOS_NAMES = {  # rmw's enum values -> the names of metadata version 9
    "history": {0: "system_default", 1: "keep_last", 2: "keep_all"},
    "reliability": {0: "system_default", 1: "reliable", 2: "best_effort"},
    "durability": {0: "system_default", 1: "transient_local", 2: "volatile"},
    "liveliness": {0: "system_default", 1: "automatic", 3: "manual_by_topic"},
}
_INFINITE = {"sec": 2147483647, "nsec": 4294967295}


def qos_profile_dict(history: int, depth: int, reliability: int, durability: int, liveliness: int) -> dict:
    """One offered QoS profile as rosbag2 writes it (version 9: policy names, not numbers)."""
    return {"history": _QOS_NAMES["history"].get(history, "unknown"), "depth": int(depth),
            "reliability": _QOS_NAMES["reliability"].get(reliability, "unknown"),
            "durability": _QOS_NAMES["durability"].get(durability, "unknown"),
            "deadline": dict(_INFINITE), "lifespan": dict(_INFINITE),
            "liveliness": _QOS_NAMES["liveliness"].get(liveliness, "unknown"),
            "liveliness_lease_duration": dict(_INFINITE), "avoid_ros_namespace_conventions": False}


def offered_qos(channel_metadata: dict) -> list[dict]:
    """The offered QoS profiles of a channel (its ``offered_qos_profiles`` metadata, YAML of
    rosbag2 version 9 or older, whose policies are numbers)."""
    try:
        profiles = yaml.safe_load(channel_metadata.get("offered_qos_profiles", "") or "[]") or []
    except yaml.YAMLError:
        return []
    out = []
    for q in profiles if isinstance(profiles, list) else []:
        if isinstance(q, dict):
            q = dict(q)
            for k, names in _QOS_NAMES.items():
                if isinstance(q.get(k), int):
                    q[k] = names.get(q[k], "unknown")
            out.append(q)
    return out


_MAGIC = b"\x89MCAP0\r\n"


def _complete(path: Path) -> bool:
    with open(path, "rb") as f:
        f.seek(0, 2)
        if f.tell() < 2 * len(_MAGIC):
            return False
        f.seek(-len(_MAGIC), 2)
        return f.read() == _MAGIC


def recover(path) -> int:
    """Rewrite an MCAP file that has no footer (its writer was killed) as a complete one with the
    records it holds up to the last complete one (as ``mcap recover`` does); returns the number
    of messages kept. Readers that need the summary, such as rosbags, then open it."""
    from mcap.writer import CompressionType, Writer

    path = Path(path)
    tmp = path.with_name(path.name + ".recovering")
    n = 0
    with open(tmp, "wb") as out:
        w = Writer(out, compression=CompressionType.ZSTD)
        w.start(profile="ros2", library="contact_aware_bringup bag recover")
        schema_ids, channel_ids = {}, {}
        for rec in _records(path):
            if isinstance(rec, Schema):
                schema_ids[rec.id] = w.register_schema(rec.name, rec.encoding, rec.data)
            elif isinstance(rec, Channel) and rec.schema_id in schema_ids:
                channel_ids[rec.id] = w.register_channel(rec.topic, rec.message_encoding,
                                                         schema_ids[rec.schema_id], rec.metadata)
            elif isinstance(rec, Message) and rec.channel_id in channel_ids:
                w.add_message(channel_ids[rec.channel_id], log_time=rec.log_time, data=rec.data,
                              publish_time=rec.publish_time, sequence=rec.sequence)
                n += 1
        w.finish()
    tmp.replace(path)
    return n


def reindex(bag_dir) -> Path:
    """Rebuild ``metadata.yaml`` of a one-file bag directory from its MCAP file (for example
    after the recorder was killed), as ``ros2 bag reindex`` does; a file without its footer is
    first made complete with :func:`recover`."""
    from .msgdefs import type_hash

    if not Path(bag_dir).is_dir():
        raise BagError(f"{bag_dir} is not a directory")
    found = [x for x in Path(bag_dir).iterdir() if _STORAGE_FILE.match(x.name)]
    if len(found) != 1:
        raise BagError(f"{bag_dir}: expected one <name>_<n>.mcap file, got {len(found)}")
    f = found[0]
    if not _complete(f):
        recover(f)
    counts, types, qos = Counter(), {}, {}
    first = last = None
    for m in messages(f, decode=False):
        counts[m.topic] += 1
        if m.topic not in types:
            types[m.topic], qos[m.topic] = m.datatype, offered_qos(m.channel_metadata)
        first = m.log_time if first is None else min(first, m.log_time)
        last = m.log_time if last is None else max(last, m.log_time)
    topics = [{"name": t, "type": types[t], "count": n, "qos": qos[t], "type_hash": type_hash(types[t])}
              for t, n in sorted(counts.items())]
    return write_metadata(bag_dir, metadata(f.name, topics, first or 0, last or 0))


def _records(path):
    with open(path, "rb") as f:
        reader = StreamReader(f, skip_magic=False, emit_chunks=False)
        try:
            yield from reader.records
        except (McapError, EOFError, ValueError, AssertionError):
            return  # truncated file: stop at the last complete record


_ACTION_TYPE = re.compile(r"\b([A-Z][A-Za-z0-9]*)_(Goal|Result|Feedback|FeedbackMessage)\b")


def _decodable(schema: Schema) -> Schema:
    """The schema as mcap-ros2-support's parser takes it: it refuses the underscore of the
    message types of action topics (``Name_FeedbackMessage``), so those names lose it. The
    decoded fields are the same."""
    if not _ACTION_TYPE.search(schema.name):
        return schema
    return Schema(id=schema.id, name=_ACTION_TYPE.sub(r"\1\2", schema.name), encoding=schema.encoding,
                  data=_ACTION_TYPE.sub(r"\1\2", schema.data.decode()).encode())


def messages(path, topics=None, decode=True) -> Iterator[BagMessage]:
    path = bag_file(path)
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
                    dec = decoders[sc.id] = factory.decoder_for(ch.message_encoding, _decodable(sc))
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


def main(argv=None) -> int:
    import argparse

    ap = argparse.ArgumentParser(description="Bag directories: summary, or rebuild metadata.yaml.")
    ap.add_argument("command", choices=["info", "reindex"])
    ap.add_argument("bag", help="bag directory (or, for info, an MCAP file)")
    a = ap.parse_args(argv)
    try:
        if a.command == "reindex":
            print(f"wrote {reindex(a.bag)}")
        else:
            s = summary(a.bag)
            print(f"{bag_file(a.bag)}: {s['messages']} messages over {s['duration']:.3f} s")
            for t, v in sorted(s["topics"].items()):
                print(f"  {t:60s} {v['type']:50s} {v['count']}")
    except BagError as e:
        print(f"bag: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
