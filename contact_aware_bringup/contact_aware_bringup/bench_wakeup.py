"""What one wake-up of a 1 kHz node costs (prints figures; not a test).

A publisher process sends a 7-element ``Float64MultiArray`` every millisecond (best effort
subscriber, the 1 kHz nodes' QoS); a subscriber process with two subscriptions (one of them
quiet, as a node's contact topic between contacts) spins either with rclpy's
``executor.spin()`` or with ``contact_aware_common.wait_loop``. Printed: messages received and
the subscriber's process CPU (user + system, DDS threads included) per message, over
``--seconds`` after a second of warm-up; each spin in a fresh pair of processes, in turn.

    python -m contact_aware_bringup.bench_wakeup [--seconds 5] [--rounds 2]
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time

from contact_aware_common.ros_interface import ensure_local_discovery

ensure_local_discovery()

TOPIC = "/bench_wakeup/data"
SPINS = ("executor", "wait_loop")


def _node(name):
    import rclpy

    rclpy.init()
    return rclpy, rclpy.create_node(name)


def publish(seconds):
    from std_msgs.msg import Float64MultiArray

    from contact_aware_common import ros_interface as ri

    rclpy, node = _node("bench_wakeup_publisher")
    pub = ri.publisher(node, Float64MultiArray, TOPIC, ri.STATE_PUB_QOS)
    data = [0.0] * 7
    end = time.monotonic() + seconds
    next_t = time.monotonic()
    while time.monotonic() < end and rclpy.ok():
        pub.publish(Float64MultiArray(data=data))
        next_t += 1e-3
        time.sleep(max(0.0, next_t - time.monotonic()))
    node.destroy_node()
    rclpy.try_shutdown()


def subscribe(spin, seconds):
    """Prints ``messages cpu_seconds`` over ``seconds`` after one second of warm-up."""
    import resource
    import threading

    from rclpy.executors import SingleThreadedExecutor
    from std_msgs.msg import Float64MultiArray

    from contact_aware_common import ros_interface as ri
    from contact_aware_common.wait_loop import spin_subscriptions

    rclpy, node = _node(f"bench_wakeup_{spin}")
    count = [0]
    ri.subscription(node, Float64MultiArray, TOPIC, lambda m: count.__setitem__(0, count[0] + 1), ri.STATE_SUB_QOS)
    ri.subscription(node, Float64MultiArray, TOPIC + "_quiet", lambda m: None, ri.STATE_SUB_QOS)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    stop = threading.Event()
    if spin == "executor":
        target = lambda: [executor.spin_once(timeout_sec=None) for _ in iter(stop.is_set, True)]  # noqa: E731
    else:
        target = lambda: spin_subscriptions([node], executor, until=stop.is_set)  # noqa: E731
    thread = threading.Thread(target=target, daemon=True)
    thread.start()
    time.sleep(1.0)

    def cpu():
        r = resource.getrusage(resource.RUSAGE_SELF)
        return r.ru_utime + r.ru_stime

    c0, n0 = cpu(), count[0]
    time.sleep(seconds)
    c1, n1 = cpu(), count[0]
    stop.set()
    print(f"{n1 - n0} {c1 - c0}", flush=True)
    os._exit(0)  # the executor thread may be blocked in a wait for the next message


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=5.0)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--role", choices=["publisher", *SPINS], help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.role == "publisher":
        return publish(a.seconds)
    if a.role:
        return subscribe(a.role, a.seconds)
    me = [sys.executable, "-m", "contact_aware_bringup.bench_wakeup", "--seconds"]
    print("one subscriber of a 1 kHz topic: process CPU per message received")
    for r in range(a.rounds):
        for spin in SPINS:
            pub = subprocess.Popen(me + [str(a.seconds + 4.0), "--role", "publisher"])
            try:
                out = subprocess.run(me + [str(a.seconds), "--role", spin], capture_output=True, text=True,
                                     timeout=60 + a.seconds)
            finally:
                pub.wait(timeout=30 + a.seconds)  # it stops by itself
            try:
                n, c = out.stdout.split()[-2:]
                n, c = int(n), float(c)
                print(f"  round {r + 1}, {spin:9s}: {n} messages in {a.seconds:g} s, "
                      f"{1e6 * c / max(n, 1):.0f} us of CPU per message")
            except ValueError:
                print(f"  round {r + 1}, {spin}: no figure ({out.stderr.strip()[-300:]})")


if __name__ == "__main__":
    sys.exit(main())
