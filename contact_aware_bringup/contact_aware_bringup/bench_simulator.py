"""Simulator benchmarks (prints figures; not a test).

1. physics steps per second of the core, robot alone and full stowing scene;
2. lockstep real-time factor with a trivial echo controller (a node that answers every joint
   state with the last command) over DDS;
3. realtime mode: step period p50/p99/max and the share of steps on time.

    python -m contact_aware_bringup.bench_simulator [--seconds 5]
"""
from __future__ import annotations

import argparse
import re
import threading
import time

from contact_aware_common.ros_interface import ensure_local_discovery

ensure_local_discovery()


def physics_rate(scene, steps=5000):
    from franka_sim_bridge.simulator import make_sim

    sim = make_sim(scene_name=scene)
    sim.step(100)
    t = time.perf_counter()
    sim.step(steps)
    return steps / (time.perf_counter() - t)


def lockstep_rtf(seconds):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState
    from std_msgs.msg import Float64MultiArray

    from contact_aware_bringup.processes import NodeProcess

    from contact_aware_common import ros_interface as ri

    rclpy.init()
    node = rclpy.create_node("echo_controller")
    pub = ri.publisher(node, Float64MultiArray, ri.COMMANDS, ri.COMMAND_QOS)
    cmd = Float64MultiArray()

    def on_state(m):
        if not cmd.data:
            cmd.data = list(m.position)
        pub.publish(cmd)

    ri.subscription(node, JointState, ri.JOINT_STATES, on_state, ri.STATE_SUB_QOS)
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    stop = threading.Event()
    th = threading.Thread(target=lambda: [ex.spin_once(timeout_sec=0.05) for _ in iter(stop.is_set, True)],
                          daemon=True)
    th.start()
    sim = NodeProcess("franka_sim_bridge.sim_bridge_node",
                      {"mode": "lockstep", "duration": seconds, "lockstep_timeout": 0.05})
    sim.wait(600 + 100 * seconds)
    stop.set()
    th.join()
    node.destroy_node()
    rclpy.try_shutdown()
    return sim.output


def realtime_stats(seconds):
    from contact_aware_bringup.processes import NodeProcess

    sim = NodeProcess("franka_sim_bridge.sim_bridge_node", {"mode": "realtime", "duration": seconds})
    sim.wait(60 + 3 * seconds)
    return sim.output


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--seconds", type=float, default=5.0)
    a = ap.parse_args()
    print(f"physics, robot alone:      {physics_rate(None):9.0f} steps/s")
    print(f"physics, stowing scene:    {physics_rate('stowing'):9.0f} steps/s")
    out = lockstep_rtf(a.seconds)
    m = re.search(r"summary: (.*)", out)
    print("lockstep + echo controller:", m.group(1) if m else out[-500:])
    out = realtime_stats(a.seconds)
    m = re.search(r"summary: (.*)", out)
    print("realtime, no controller:  ", m.group(1) if m else out[-500:])


if __name__ == "__main__":
    main()
