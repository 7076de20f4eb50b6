"""Main job (for now: the simulator alone). Starts the MuJoCo Franka simulator on the stowing
scene, headless, prints once a second what it publishes, and a summary when stopped (Ctrl-C or
``--duration``). Writes a rendered frame of the scene when off-screen rendering works.

    python -m contact_aware_bringup.demo [--duration S] [--mode realtime|lockstep] [--scene NAME]

The planner, controller and estimator join this launcher with their issues (DESIGN.md).
"""
from __future__ import annotations

import argparse
import signal
import sys
import threading
import time
from datetime import datetime
from pathlib import Path

from franka_sim_bridge.ros_interface import ensure_local_discovery

ensure_local_discovery()

from .processes import NodeProcess  # noqa: E402

TOPICS = [
    ("/franka/joint_states", "sensor_msgs.msg", "JointState"),
    ("/joint_states", "sensor_msgs.msg", "JointState"),
    ("/franka_robot_state_broadcaster/external_joint_torques", "sensor_msgs.msg", "JointState"),
    ("/franka_robot_state_broadcaster/external_wrench_in_base_frame", "geometry_msgs.msg", "WrenchStamped"),
    ("/franka_robot_state_broadcaster/current_pose", "geometry_msgs.msg", "PoseStamped"),
    ("/sim/contacts", "contact_aware_msgs.msg", "ContactArray"),
    ("/clock", "rosgraph_msgs.msg", "Clock"),
]


class Monitor:
    """Counts messages per topic and keeps the latest of each (one rclpy node, own thread)."""

    def __init__(self):
        import importlib

        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        rclpy.init()
        self.rclpy = rclpy
        self.node = rclpy.create_node("demo_monitor")
        self.counts = {t: 0 for t, _, _ in TOPICS}
        self.latest = {}
        self.max_force = 0.0
        qos = QoSProfile(depth=50, reliability=ReliabilityPolicy.BEST_EFFORT)
        for topic, mod, name in TOPICS:
            cls = getattr(importlib.import_module(mod), name)
            self.node.create_subscription(cls, topic, self._cb(topic), qos)
        self.ex = SingleThreadedExecutor()
        self.ex.add_node(self.node)
        self._stop = threading.Event()
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _cb(self, topic):
        def cb(msg):
            self.counts[topic] += 1
            self.latest[topic] = msg
            if topic == "/sim/contacts":
                for c in msg.contacts:
                    self.max_force = max(self.max_force, c.force)
        return cb

    def _spin(self):
        while not self._stop.is_set():
            self.ex.spin_once(timeout_sec=0.05)

    def close(self):
        self._stop.set()
        self.thread.join(timeout=5)
        self.node.destroy_node()
        self.rclpy.try_shutdown()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=0.0, help="wall seconds to run (0 = until Ctrl-C)")
    ap.add_argument("--mode", default="realtime", choices=["realtime", "lockstep"])
    ap.add_argument("--scene", default="stowing")
    ap.add_argument("--out", default="runs", help="output directory for the run")
    a = ap.parse_args(argv)

    run_dir = Path(a.out) / datetime.now().strftime("%Y%m%d-%H%M%S")
    run_dir.mkdir(parents=True, exist_ok=True)
    params = {"scene": a.scene, "mode": a.mode, "render_png": str(run_dir / "scene.png"),
              "lockstep_wait_first_command": False, "lockstep_timeout": 0.001}
    print(f"[demo] run directory {run_dir}; starting the simulator ({a.mode}, scene {a.scene})", flush=True)
    monitor = Monitor()
    sim = NodeProcess("franka_sim_bridge.sim_bridge_node", params, log_path=run_dir / "sim.log")
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    t0 = time.monotonic()
    last = dict(monitor.counts)
    try:
        while not stop.is_set() and sim.alive():
            stop.wait(1.0)
            if a.duration and time.monotonic() - t0 >= a.duration:
                break
            now = dict(monitor.counts)
            rates = ", ".join(f"{t.rsplit('/', 1)[-1]} {now[t] - last[t]}/s" for t, _, _ in TOPICS if now[t])
            last = now
            pose = monitor.latest.get("/franka_robot_state_broadcaster/current_pose")
            js = monitor.latest.get("/franka/joint_states")
            cs = monitor.latest.get("/sim/contacts")
            line = f"[demo] t={time.monotonic() - t0:5.1f}s  received: {rates or 'nothing yet'}"
            if pose is not None:
                p = pose.pose.position
                line += f"  ee=({p.x:.3f}, {p.y:.3f}, {p.z:.3f})"
            if js is not None:
                line += f"  q=[{', '.join(f'{v:.2f}' for v in js.position)}]"
            if cs is not None:
                line += f"  contacts={len(cs.contacts)}"
            print(line, flush=True)
    finally:
        sim.stop()
        monitor.close()
    total = sum(monitor.counts.values())
    print("[demo] simulator:", next((l.split("summary: ", 1)[1] for l in sim.output.splitlines()
                                     if "summary: " in l), "no summary (see sim.log)"))
    print(f"[demo] received {total} messages: " + ", ".join(f"{t} {n}" for t, n in monitor.counts.items()))
    print(f"[demo] peak ground-truth contact force {monitor.max_force:.2f} N; "
          f"scene frame: {run_dir / 'scene.png' if (run_dir / 'scene.png').exists() else 'not rendered'}")
    return 0 if sim.proc.returncode in (0, -signal.SIGINT) else 1


if __name__ == "__main__":
    sys.exit(main())
