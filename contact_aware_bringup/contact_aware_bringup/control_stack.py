"""Plain-Python launcher: simulator + stiffness estimator + contact-aware controller on a scene.

    python -m contact_aware_bringup.control_stack [--scene stowing] [--mode lockstep]
        [--law qp|plain|nullspace] [--force-limit 10] [--force-source measured|joint_torque]

Runs until Ctrl-C (every process is stopped). ``start_stack`` is the same for tests and other
launchers; in lockstep all nodes use the simulator's /clock (``use_sim_time``).
"""
from __future__ import annotations

import argparse
import signal
import threading
from pathlib import Path

from contact_aware_common.ros_interface import ensure_local_discovery

ensure_local_discovery()

from .processes import NodeProcess  # noqa: E402


def start_stack(scene="stowing", *, mode="lockstep", law="qp", force_limit=10.0,
                force_source="measured", log_dir=None, sim_params=None, controller_params=None,
                estimator_params=None, estimator=True):
    log = Path(log_dir) if log_dir else None
    if log:
        log.mkdir(parents=True, exist_ok=True)
    sim_time = mode == "lockstep"
    procs = []
    sp = {"scene": scene, "mode": mode, "lockstep_timeout": 0.5}
    sp.update(sim_params or {})
    cp = {"law": law, "force_limit": float(force_limit), "use_sim_time": sim_time}
    cp.update(controller_params or {})
    args_contacts = []
    if estimator:
        ep = {"force_source": force_source, "use_sim_time": sim_time}
        ep.update(estimator_params or {})
        procs.append(NodeProcess("contact_aware_control.estimator_node", ep, name="estimator",
                                 log_path=log / "estimator.log" if log else None,
                                 args=["--ros-args", "-r", "/contacts/measured:=/sim/contacts"]))
    else:  # the controller reads the simulator's ground truth directly
        args_contacts = ["--ros-args", "-r", "/contacts/estimated:=/sim/contacts"]
    procs.append(NodeProcess("contact_aware_control.controller_node", cp, name="controller",
                             log_path=log / "controller.log" if log else None, args=args_contacts))
    procs.append(NodeProcess("franka_sim_bridge.sim_bridge_node", sp, name="sim",
                             log_path=log / "sim.log" if log else None))
    return procs


def stop_stack(procs):
    for p in reversed(procs):
        p.stop()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scene", default="stowing")
    ap.add_argument("--mode", default="lockstep", choices=["lockstep", "realtime"])
    ap.add_argument("--law", default="qp", choices=["qp", "plain", "nullspace"])
    ap.add_argument("--force-limit", type=float, default=10.0)
    ap.add_argument("--force-source", default="measured", choices=["measured", "joint_torque"])
    ap.add_argument("--log-dir", default=None)
    a = ap.parse_args(argv)
    procs = start_stack(a.scene, mode=a.mode, law=a.law, force_limit=a.force_limit,
                        force_source=a.force_source, log_dir=a.log_dir)
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    print(f"[control_stack] running {', '.join(p.name for p in procs)}; Ctrl-C stops", flush=True)
    while not stop.is_set() and all(p.alive() for p in procs):
        stop.wait(0.5)
    stop_stack(procs)
    for p in procs:
        tail = p.output.strip().splitlines()[-2:]
        print(f"[control_stack] {p.name}: " + " | ".join(tail))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
