"""mcap_player: replays an MCAP bag with its original timing.

Parameters: ``input`` (a bag directory, or its MCAP file), ``rate`` (time factor, 2.0 = twice
as fast), ``start_offset`` (seconds into the bag), ``loop``, ``topics`` (empty = all), ``clock`` (publish /clock with the
bag's time at ``clock_rate`` Hz, for nodes on use_sim_time), ``wait_for_subscribers`` (up to
that many seconds until every topic has a subscriber) and ``delay`` (seconds more before
playing, so that the subscribers also match the player), ``wait_for_all_acked`` (up to that many
seconds, after the last message, until every subscriber of a reliable topic has acknowledged all
of it, like ``ros2 bag play --wait-for-all-acked``; a player that exits at once can take its
last unacknowledged messages with it; 0 = do not wait). Messages are published as the
recorded CDR bytes, with each channel's recorded reliability.

    python -m contact_aware_bringup.play --ros-args -p input:=runs/<date-time> -p rate:=1.0
"""
from __future__ import annotations

import sys
import time

from contact_aware_common.ros_interface import ensure_local_discovery, stamp_from_seconds

ensure_local_discovery()

import rclpy  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402

from contact_aware_common import ros_interface as ri  # noqa: E402

from . import bag  # noqa: E402
from .record import message_class  # noqa: E402


def reliability_of(metadata: dict) -> ReliabilityPolicy:
    profiles = bag.offered_qos(metadata)
    best_effort = any(q.get("reliability") == "best_effort" for q in profiles)
    return ReliabilityPolicy.BEST_EFFORT if best_effort else ReliabilityPolicy.RELIABLE


class Player(Node):
    def __init__(self):
        super().__init__("mcap_player")
        for name, default in (("input", ""), ("rate", 1.0), ("start_offset", 0.0), ("loop", False),
                              ("topics", [""]), ("clock", False), ("clock_rate", 100.0),
                              ("wait_for_subscribers", 0.0), ("delay", 0.0), ("wait_for_all_acked", 5.0)):
            self.declare_parameter(name, default)
        gp = lambda n: self.get_parameter(n).value  # noqa: E731
        self.path = gp("input")
        self.rate = float(gp("rate"))
        if not self.path:
            raise ValueError("parameter 'input' (the bag) is required")
        if not self.rate > 0:
            raise ValueError("parameter 'rate' must be > 0")
        sel = {t for t in gp("topics") if t}
        self.msgs = [m for m in bag.messages(self.path, topics=sel or None, decode=False)]
        if not self.msgs:
            raise ValueError(f"no messages to play in {self.path}")
        self.msgs.sort(key=lambda m: m.log_time)
        t0 = self.msgs[0].log_time + int(float(gp("start_offset")) * 1e9)
        self.msgs = [m for m in self.msgs if m.log_time >= t0]
        self.t0 = t0
        self.loop = bool(gp("loop"))
        self.pubs = {}
        for m in self.msgs:
            if m.topic not in self.pubs:
                qos = QoSProfile(depth=100, reliability=reliability_of(m.channel_metadata))
                self.pubs[m.topic] = self.create_publisher(message_class(m.datatype), m.topic, qos)
        self.clock_pub = self.create_publisher(Clock, "/clock", 10) if gp("clock") else None
        self.clock_period = 1.0 / float(gp("clock_rate"))
        self.wait_subs = float(gp("wait_for_subscribers"))
        self.delay = float(gp("delay"))  # s before playing (ros2 bag play --delay): lets late readers match
        self.wait_acked = float(gp("wait_for_all_acked"))
        self.published = 0

    def run(self):
        if self.wait_subs > 0:
            end = time.monotonic() + self.wait_subs
            while time.monotonic() < end and not all(p.get_subscription_count() for p in self.pubs.values()):
                time.sleep(0.01)
        time.sleep(max(0.0, self.delay))
        while rclpy.ok():
            start = time.perf_counter()
            next_clock = 0.0
            for m in self.msgs:
                due = start + (m.log_time - self.t0) * 1e-9 / self.rate
                while True:
                    now = time.perf_counter()
                    if self.clock_pub is not None and now - start >= next_clock:
                        self.clock_pub.publish(Clock(clock=stamp_from_seconds(
                            (self.t0 * 1e-9) + (now - start) * self.rate)))
                        next_clock += self.clock_period
                    if now >= due:
                        break
                    time.sleep(min(due - now, self.clock_period if self.clock_pub else 0.01))
                self.pubs[m.topic].publish(m.data)
                self.published += 1
            if not self.loop:
                break
        if self.wait_acked > 0:
            from rclpy.duration import Duration

            end = time.monotonic() + self.wait_acked
            for topic, pub in self.pubs.items():
                if pub.qos_profile.reliability == ReliabilityPolicy.RELIABLE:
                    left = max(0.0, end - time.monotonic())
                    if not pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9))):
                        self.get_logger().warning(f"{topic}: not every subscriber acknowledged every message")


def main(args=None):
    return ri.run_node(Player, "mcap_player", spin=lambda node: node.run(), args=args,
                       on_exit=lambda node: print(f"[mcap_player] published {node.published} messages "
                                                  f"from {node.path}", flush=True))

if __name__ == "__main__":
    sys.exit(main())
