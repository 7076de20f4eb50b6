"""Plain-Python launcher: simulator + stiffness estimator + contact-aware controller on a scene.

    python -m contact_aware_bringup.control_stack [--params-file stowing] [--scene S] [--mode lockstep]
        [--law qp|plain|nullspace] [--force-limit N] [--force-source measured|joint_torque]
        [--sensing skin|torque]

``--sensing skin`` (default): the simulator's ground-truth contacts stand in for a perfect
tactile skin (/contacts/measured := /sim/contacts). ``--sensing torque``: what a Franka has, the
contact localiser turns joint states and external joint torques into /contacts/measured, and no
ground truth reaches the nodes (it stays on /sim/contacts, for the bag and the judging only).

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


SENSING = ("skin", "torque")


def start_stack(scene=None, *, mode="lockstep", law=None, force_limit=None, force_source=None,
                log_dir=None, sim_params=None, controller_params=None, estimator_params=None,
                estimator=True, params_file=None, sensing="skin", container=False):
    """Starts the simulator, the estimator (unless ``estimator`` is False: the controller then
    reads the ground truth) and the controller. Each node gets ``params_file`` (a ROS 2
    parameters file) and, as overrides, only the arguments given here (None: the file's value,
    or the node's default). ``mode`` is the simulator's timing; in lockstep every node runs on
    its /clock. ``sensing``: where /contacts/measured comes from (module docstring).
    ``container``: the estimator and the controller in one process, one executor
    (``contact_aware_control.control_container``) instead of one process each; the process is
    named "controller"."""
    if sensing not in SENSING:
        raise ValueError(f"sensing must be one of {SENSING}, got {sensing!r}")
    if sensing == "torque" and not estimator:
        raise ValueError("sensing 'torque' needs the estimator (the controller would read the ground truth)")
    if container and not estimator:
        raise ValueError("container runs the estimator with the controller: it needs the estimator")
    log = Path(log_dir) if log_dir else None
    if log:
        log.mkdir(parents=True, exist_ok=True)
    given = lambda **kw: {k: v for k, v in kw.items() if v is not None}  # noqa: E731
    sim_time = mode == "lockstep"
    procs = []
    sp = given(scene=scene, mode=mode)
    sp.update(sim_params or {})
    cp = given(law=law, force_limit=None if force_limit is None else float(force_limit), use_sim_time=sim_time,
               scene=scene)
    cp.update(controller_params or {})
    args_contacts = []
    if sensing == "torque":
        procs.append(NodeProcess("contact_aware_control.localizer_node", given(scene=scene, use_sim_time=sim_time),
                                 name="localizer", log_path=log / "localizer.log" if log else None,
                                 params_file=params_file))
    if estimator:
        ep = given(force_source=force_source, use_sim_time=sim_time)
        ep.update(estimator_params or {})
    skin_remap = "/contacts/measured:=/sim/contacts"  # the estimator's, with sensing skin
    if container:
        clash = {k for k in set(cp) & set(ep) if cp[k] != ep[k]}
        if clash:  # a -p override reaches both nodes of the process
            raise ValueError(f"container: controller and estimator parameters differ for {sorted(clash)}")
        args = ["--ros-args", "-r", "stiffness_estimator:" + skin_remap] if sensing == "skin" else []
        procs.append(NodeProcess("contact_aware_control.control_container", {**ep, **cp}, name="controller",
                                 log_path=log / "controller.log" if log else None, args=args,
                                 params_file=params_file))
    else:
        if estimator:
            procs.append(NodeProcess("contact_aware_control.estimator_node", ep, name="estimator",
                                     log_path=log / "estimator.log" if log else None, params_file=params_file,
                                     args=["--ros-args", "-r", skin_remap] if sensing == "skin" else []))
        else:  # the controller reads the simulator's ground truth directly
            args_contacts = ["--ros-args", "-r", "/contacts/estimated:=/sim/contacts"]
        procs.append(NodeProcess("contact_aware_control.controller_node", cp, name="controller",
                                 log_path=log / "controller.log" if log else None, args=args_contacts,
                                 params_file=params_file))
    procs.append(NodeProcess("franka_sim_bridge.sim_bridge_node", sp, name="sim",
                             log_path=log / "sim.log" if log else None, params_file=params_file))
    return procs


def stop_stack(procs):
    for p in reversed(procs):
        p.stop()


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--params-file", default="stowing", help="config/params name or path ('' for none)")
    ap.add_argument("--scene", default=None, help="override of the file's scene")
    ap.add_argument("--mode", default="lockstep", choices=["lockstep", "realtime"])
    ap.add_argument("--law", default=None, choices=["qp", "plain", "nullspace"])
    ap.add_argument("--force-limit", type=float, default=None)
    ap.add_argument("--force-source", default=None, choices=["measured", "joint_torque"])
    ap.add_argument("--sensing", default="skin", choices=SENSING,
                    help="skin: the simulator's contacts as a perfect skin; torque: the contact localiser")
    ap.add_argument("--container", action="store_true",
                    help="the estimator and the controller in one process (control_container)")
    ap.add_argument("--log-dir", default=None)
    a = ap.parse_args(argv)
    from contact_aware_common.config import ConfigError, load_params_file

    try:
        params_file = load_params_file(a.params_file)[0] if a.params_file else None
    except ConfigError as e:
        ap.error(str(e))
    procs = start_stack(a.scene, mode=a.mode, law=a.law, force_limit=a.force_limit,
                        force_source=a.force_source, log_dir=a.log_dir, params_file=params_file,
                        sensing=a.sensing, container=a.container)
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
