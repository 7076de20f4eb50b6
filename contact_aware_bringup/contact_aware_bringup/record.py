"""mcap_recorder: records ROS 2 topics into a rosbag2 bag directory that ros2 bag, rosbags and
Foxglove open.

``output`` is the bag directory (as ``ros2 bag record -o``; it may exist if it holds no bag):
the recorder writes ``<output>/<name>_0.mcap`` (profile ``ros2``, ``ros2msg`` schemas with their
dependencies, ``cdr`` payloads taken as the raw serialized bytes, no re-encoding,
``offered_qos_profiles`` channel metadata, log times in nanoseconds of the node's clock) and, on
a clean stop (SIGINT/SIGTERM), ``<output>/metadata.yaml``. Chunks are flushed to the file as they
fill, so a recorder killed with SIGKILL leaves a file readable up to its last chunk, whose
metadata ``python -m contact_aware_bringup.bag reindex <output>`` (or ``ros2 bag reindex``)
rebuilds.

Action topics are recorded too: the feedback (``<action>/_action/feedback``, type
``pkg/action/Name_FeedbackMessage``) and the status. A topic whose message type or definition
cannot be found is an error: it is logged, the recorder goes on with the other topics, and it
exits with status 1 and names the topics it could not record.

    python -m contact_aware_bringup.record --ros-args -p output:=my_bag -p topics:="['/a','/b']"
"""
from __future__ import annotations

import importlib
import sys
import time
from pathlib import Path

from contact_aware_common.ros_interface import ensure_local_discovery

ensure_local_discovery()

from mcap.writer import CompressionType, Writer  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy, DurabilityPolicy  # noqa: E402

from contact_aware_common import ros_interface as ri  # noqa: E402

import yaml  # noqa: E402

from . import bag  # noqa: E402
from .msgdefs import definition, normalize, type_hash  # noqa: E402

# the parts of an action that its topics carry, as rosidl names them in pkg/action/Name_<part>
_ACTION_PARTS = {"Goal": ("Goal",), "Result": ("Result",), "Feedback": ("Feedback",),
                 "FeedbackMessage": ("Impl", "FeedbackMessage")}


def message_class(datatype: str):
    """The Python class of a message type, the message types of action topics included
    (``pkg/action/Name_FeedbackMessage`` is ``pkg.action.Name.Impl.FeedbackMessage``)."""
    pkg, kind, name = normalize(datatype).split("/")
    module = importlib.import_module(f"{pkg}.{kind}")
    if kind == "action" and not hasattr(module, name):
        base, _, part = name.rpartition("_")
        obj = getattr(module, base)
        for attr in _ACTION_PARTS.get(part, (part,)):
            obj = getattr(obj, attr)
        return obj
    return getattr(module, name)


def qos_profiles(infos) -> list[dict]:
    return [bag.qos_profile_dict(int(i.qos_profile.history), i.qos_profile.depth, int(i.qos_profile.reliability),
                                 int(i.qos_profile.durability), int(i.qos_profile.liveliness)) for i in infos]


class Recorder(Node):
    def __init__(self):
        super().__init__("mcap_recorder")
        self.declare_parameter("output", time.strftime("rosbag2_%Y_%m_%d-%H_%M_%S"))
        self.declare_parameter("topics", [""])
        self.declare_parameter("chunk_size", 262144)
        self.declare_parameter("discovery_period", 0.2)
        self.bag_dir = Path(self.get_parameter("output").value)
        if self.bag_dir.suffix == ".mcap":
            raise ValueError(f"output '{self.bag_dir}' must be a bag directory (as ros2 bag record -o), "
                             "not an .mcap file")
        if self.bag_dir.exists() and (not self.bag_dir.is_dir() or bag.holds_bag(self.bag_dir)):
            raise ValueError(f"output '{self.bag_dir}' exists and is not an empty directory without a bag")
        self.bag_dir.mkdir(parents=True, exist_ok=True)
        out = self.bag_dir / bag.storage_file_name(self.bag_dir)
        self.topics = {t for t in self.get_parameter("topics").value if t}
        self.file = open(out, "wb")
        self._pos = 0
        self.writer = Writer(self.file, chunk_size=int(self.get_parameter("chunk_size").value),
                             compression=CompressionType.ZSTD)
        self.writer.start(profile="ros2", library="contact_aware_bringup mcap_recorder")
        self.schemas, self.channels, self.subs, self.counts = {}, {}, {}, {}
        self.types, self.qos, self.first, self.last = {}, {}, None, None
        self.failed: dict[str, str] = {}  # topic -> why it could not be recorded
        self.path = out
        self.t_start = time.monotonic()
        self.create_timer(float(self.get_parameter("discovery_period").value), self._discover)
        self.get_logger().info(f"recording {sorted(self.topics) or 'all topics'} to {out}")
        self._discover()

    def _discover(self):
        for topic, types in self.get_topic_names_and_types():
            if topic in self.subs or (self.topics and topic not in self.topics):
                continue
            if topic in ("/rosout", "/parameter_events") and topic not in self.topics:
                continue
            infos = self.get_publishers_info_by_topic(topic)
            if not infos:
                continue  # no publisher yet (maybe only our own subscription): QoS unknown
            datatype = normalize(types[0])
            try:
                cls = message_class(datatype)
                if datatype not in self.schemas:
                    self.schemas[datatype] = self.writer.register_schema(
                        datatype, "ros2msg", definition(datatype).encode())
            except (ImportError, AttributeError, FileNotFoundError, ValueError) as e:
                self.get_logger().error(f"cannot record {topic} ({datatype}): {e}")
                self.failed[topic] = f"{datatype}: {e}"
                self.subs[topic] = None
                continue
            best_effort = any(i.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT for i in infos)
            latched = infos and all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos)
            qos = QoSProfile(depth=1000,
                             reliability=ReliabilityPolicy.BEST_EFFORT if best_effort else ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)
            self.qos[topic] = qos_profiles(infos)
            ch = self.writer.register_channel(topic, "cdr", self.schemas[datatype],
                                              {"offered_qos_profiles": yaml.safe_dump(self.qos[topic])})
            self.channels[topic] = ch
            self.types[topic] = datatype
            self.counts[topic] = 0
            # without rclpy's default QoS event handlers (ros_interface.subscription): the QoS
            # follows the publishers' own, and with two handlers a topic the executor's every
            # wake-up cost 393 us of CPU for 20 topics against 140 us without, a message each at
            # the 1 kHz topics
            self.subs[topic] = ri.subscription(self, cls, topic, self._writer_for(topic, ch), qos, raw=True)
            self.get_logger().info(f"subscribed to {topic} ({datatype}, "
                                   f"{'best effort' if best_effort else 'reliable'}"
                                   f"{', transient local' if latched else ''})")

    def _writer_for(self, topic, channel_id):
        def cb(data: bytes):
            t = self.get_clock().now().nanoseconds
            self.writer.add_message(channel_id, log_time=t, data=data, publish_time=t,
                                    sequence=self.counts[topic])
            self.counts[topic] += 1
            self.first = t if self.first is None else self.first
            self.last = t
            if self.counts[topic] == 1:
                self.get_logger().info(f"first message on {topic}")
            pos = self.file.tell()
            if pos != self._pos:  # a chunk was written: push it to the OS (survives SIGKILL)
                self.file.flush()
                self._pos = pos
        return cb

    def close(self):
        self.writer.finish()
        self.file.flush()
        self.file.close()
        topics = [{"name": t, "type": self.types[t], "count": n, "qos": self.qos[t],
                   "type_hash": type_hash(self.types[t])} for t, n in sorted(self.counts.items())]
        bag.write_metadata(self.bag_dir, bag.metadata(self.path.name, topics, self.first or 0, self.last or 0))


def _close(node) -> int:
    node.close()
    total = sum(node.counts.values())
    print(f"[mcap_recorder] wrote {total} messages in {time.monotonic() - node.t_start:.1f} s to "
          f"{node.bag_dir}: " + ", ".join(f"{t} {n}" for t, n in sorted(node.counts.items())), flush=True)
    if node.failed:
        print(f"[mcap_recorder] FAILED to record {len(node.failed)} topics: "
              + "; ".join(f"{t} ({why})" for t, why in sorted(node.failed.items())), file=sys.stderr, flush=True)
        return 1
    return 0


def main(args=None):
    return ri.run_node(Recorder, "mcap_recorder", on_exit=_close, args=args, wait_loop=True)

if __name__ == "__main__":
    sys.exit(main())
