"""mcap_recorder: records ROS 2 topics into one MCAP file that ros2 bag and Foxglove open.

Profile ``ros2``, ``ros2msg`` schemas with their dependencies, ``cdr`` payloads taken as the raw
serialized bytes (no re-encoding), ``offered_qos_profiles`` channel metadata, log times in
nanoseconds of the node's clock. Chunks are flushed to the file as they fill, so a
recorder killed with SIGKILL leaves a file readable up to its last chunk; a clean stop (SIGINT)
writes the summary and the footer and reports what was recorded.

    python -m contact_aware_bringup.record --ros-args -p output:=run.mcap -p topics:="['/a','/b']"
"""
from __future__ import annotations

import importlib
import sys
import time

from franka_sim_bridge.ros_interface import ensure_local_discovery

ensure_local_discovery()

from mcap.writer import CompressionType, Writer  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy, DurabilityPolicy  # noqa: E402

from franka_sim_bridge import ros_interface as ri  # noqa: E402

from .msgdefs import definition, normalize  # noqa: E402


def message_class(datatype: str):
    pkg, kind, name = normalize(datatype).split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


def qos_yaml(infos) -> str:
    rows = []
    for i in infos:
        q = i.qos_profile
        rows.append(
            f"- history: {int(q.history)}\n  depth: {int(q.depth)}\n  reliability: {int(q.reliability)}\n"
            f"  durability: {int(q.durability)}\n  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n"
            f"  lifespan:\n    sec: 2147483647\n    nsec: 4294967295\n  liveliness: {int(q.liveliness)}\n"
            f"  liveliness_lease_duration:\n    sec: 2147483647\n    nsec: 4294967295\n"
            f"  avoid_ros_namespace_conventions: false")
    return "\n".join(rows) if rows else "[]"


class Recorder(Node):
    def __init__(self):
        super().__init__("mcap_recorder")
        self.declare_parameter("output", "recording.mcap")
        self.declare_parameter("topics", [""])
        self.declare_parameter("chunk_size", 262144)
        self.declare_parameter("discovery_period", 0.2)
        out = self.get_parameter("output").value
        self.topics = {t for t in self.get_parameter("topics").value if t}
        self.file = open(out, "wb")
        self._pos = 0
        self.writer = Writer(self.file, chunk_size=int(self.get_parameter("chunk_size").value),
                             compression=CompressionType.ZSTD)
        self.writer.start(profile="ros2", library="contact_aware_bringup mcap_recorder")
        self.schemas, self.channels, self.subs, self.counts = {}, {}, {}, {}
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
                self.get_logger().warning(f"cannot record {topic} ({datatype}): {e}")
                self.subs[topic] = None
                continue
            best_effort = any(i.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT for i in infos)
            latched = infos and all(i.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for i in infos)
            qos = QoSProfile(depth=1000,
                             reliability=ReliabilityPolicy.BEST_EFFORT if best_effort else ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)
            ch = self.writer.register_channel(topic, "cdr", self.schemas[datatype],
                                              {"offered_qos_profiles": qos_yaml(infos)})
            self.channels[topic] = ch
            self.counts[topic] = 0
            self.subs[topic] = self.create_subscription(cls, topic, self._writer_for(topic, ch), qos, raw=True)
            self.get_logger().info(f"subscribed to {topic} ({datatype}, "
                                   f"{'best effort' if best_effort else 'reliable'}"
                                   f"{', transient local' if latched else ''})")

    def _writer_for(self, topic, channel_id):
        def cb(data: bytes):
            t = self.get_clock().now().nanoseconds
            self.writer.add_message(channel_id, log_time=t, data=data, publish_time=t,
                                    sequence=self.counts[topic])
            self.counts[topic] += 1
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


def _close(node):
    node.close()
    total = sum(node.counts.values())
    print(f"[mcap_recorder] wrote {total} messages in {time.monotonic() - node.t_start:.1f} s to "
          f"{node.path}: " + ", ".join(f"{t} {n}" for t, n in sorted(node.counts.items())), flush=True)


def main(args=None):
    return ri.run_node(Recorder, "mcap_recorder", on_exit=_close, args=args)

if __name__ == "__main__":
    sys.exit(main())
