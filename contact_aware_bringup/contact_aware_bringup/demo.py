"""Main job: the simulated stowing demo, end to end.

Starts the MuJoCo simulator on the stowing scene, the stiffness estimator, the contact-aware
controller, the contact-aware planner and the MCAP recorder (all topics); sends a PlanReach goal
for the scene's goal inside the cabinet, executes the planned trajectory with ExecuteTrajectory,
prints progress and a summary (plan time, mode, success, peak contact force against f_max, final
end-effector error), and writes the report of the bag.

    python -m contact_aware_bringup.demo [--mode lockstep|realtime] [--plan-mode any|above|below|no_contact]
        [--params-file stowing] [--force-limit N] [--seed 0] [--out runs] [--run-dir DIR] [--no-report]

The nodes' configuration is the parameters file (``config/params/stowing.yaml``, passed to
every node with ``--params-file``); the options that set node parameters (``--scene``,
``--force-limit``, ``--law``, ``--velocity-scale``, ``--collision-margin``,
``--impact-distance``, ``--stiffness-confidence``, ``--stiffness-regression``,
``--stiffness-variance``) are passed as overrides only when given.

Everything of a run goes to one directory, which is a rosbag2 bag directory
(``<name>_0.mcap`` and ``metadata.yaml``, see ``bag``), with ``summary.json``, ``report/`` (PNG
figures, ``report.txt``, rendered frames) and one log per node. Ctrl-C, SIGTERM or a closed
output pipe (``make demo | head``) cancel the running goal and stop every process; the bag is
closed (exit status 130). Exit status 0 when the arm reached the goal within 1 cm with no contact
force above 1.1 f_max.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import signal
import sys
import threading
import time
from datetime import datetime
from pathlib import Path

import numpy as np

from contact_aware_common.ros_interface import ensure_local_discovery

ensure_local_discovery()

from contact_aware_common import ros_interface as ri  # noqa: E402
from contact_aware_common.config import ConfigError, load_params_file, load_scene  # noqa: E402
from contact_aware_control.stiffness_estimation import REGRESSIONS, VARIANCES  # noqa: E402
from contact_aware_common.parameters import effective  # noqa: E402

from .bag import holds_bag  # noqa: E402
from .control_stack import start_stack, stop_stack  # noqa: E402
from .processes import NodeProcess  # noqa: E402
from .spinner import ActionCaller, Spinner, poll  # noqa: E402

PLAN_MODES = {"no_contact": 0, "above": 1, "below": 2, "any": 255}
MODE_NAMES = {0: "NO_CONTACT", 1: "ABOVE", 2: "BELOW", 255: "ANY"}
GOAL_TOLERANCE_M = 0.01     # end-effector distance that counts as reached
FORCE_TOLERANCE = 1.1       # peak contact force allowed, as a multiple of f_max


class Interrupted(Exception):
    pass


class SimulatorFault(RuntimeError):
    """The simulator stopped the arm (physics fault): the run ends at once."""


class NodeExited(RuntimeError):
    """A node of the run exited by itself while the demo waited on it: the run ends at once."""


class DemoClient:
    """The launcher's own rclpy node (own thread): action clients, and a monitor of the
    ground-truth contacts and the end-effector pose."""

    def __init__(self, stop: threading.Event):
        import rclpy
        from rclpy.signals import SignalHandlerOptions

        from contact_aware_msgs.msg import ContactArray
        from geometry_msgs.msg import PoseStamped
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from std_msgs.msg import String

        rclpy.init(signal_handler_options=SignalHandlerOptions.NO)  # Ctrl-C is ours
        self.rclpy, self.stop = rclpy, stop
        self.node = rclpy.create_node("stowing_demo")
        self.lock = threading.Lock()
        self.peaks: dict[str, float] = {}   # "link/object" -> peak ground-truth force
        self.pose = None
        self.fault = ""
        self.actions = {}
        self.procs = []   # the run's node processes (NodeProcess): one that exits ends a wait
        reliable = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        # without rclpy's default QoS event handlers (ros_interface.subscription): the ground
        # truth comes at 1 kHz, and every handler costs at each of the executor's wake-ups
        ri.subscription(self.node, ContactArray, ri.SIM_CONTACTS, self._on_contacts, reliable)
        ri.subscription(self.node, PoseStamped, ri.CURRENT_POSE, self._on_pose, ri.STATE_SUB_QOS)
        ri.subscription(self.node, String, ri.SIM_FAULT, self._on_fault, ri.FAULT_QOS)
        self.spinner = Spinner(self.node)

    def _on_contacts(self, msg):
        with self.lock:
            for c in msg.contacts:
                k = f"{c.link}/{c.object}"
                self.peaks[k] = max(self.peaks.get(k, 0.0), c.force)

    def _on_fault(self, msg):
        self.fault = self.fault or msg.data

    def _on_pose(self, msg):
        p = msg.pose.position
        self.pose = np.array([p.x, p.y, p.z])

    def recording(self, topic: str) -> bool:
        """The recorder (node ``mcap_recorder``) subscribes to ``topic``: it discovers topics
        every 0.2 s, so a topic that appeared just now may not be recorded yet."""
        return any(i.node_name == "mcap_recorder" for i in self.node.get_subscriptions_info_by_topic(topic))

    def _exited(self):
        return next((p for p in self.procs if not p.alive()), None)

    def wait(self, predicate, timeout) -> bool:
        """Waits until predicate() holds (True) or timeout (False); Interrupted on Ctrl-C,
        SimulatorFault as soon as the simulator reports a fault, NodeExited as soon as a node
        of the run has exited (with its exit status and last line of output)."""
        held = poll(lambda: self.stop.is_set() or bool(self.fault) or self._exited() is not None or predicate(),
                    timeout)
        if self.stop.is_set():
            raise Interrupted("stopped")
        if self.fault:
            raise SimulatorFault(f"simulator fault: {self.fault}")
        gone = self._exited()
        if gone is not None:
            last = next((l for l in reversed(gone.output.splitlines()) if l.strip()), "")
            raise NodeExited(f"the {gone.name} exited by itself (status {gone.proc.returncode}): {last[-300:]}")
        return held

    def run_action(self, action_type, name, goal, timeout, show_feedback):
        """Sends a goal and waits for its result; prints feedback once a second; Ctrl-C
        cancels the goal (and raises Interrupted)."""
        # one ActionCaller per action (see spinner.py), destroyed with the node
        action = self.actions.get(name)
        if action is None:
            action = self.actions[name] = ActionCaller(self.spinner, action_type, name, wait=self.wait)
        if not action.wait_for_server(60):
            raise TimeoutError(f"timed out after 60 s waiting for {name}")
        last = [0.0]

        def fb(f):
            if time.monotonic() - last[0] >= 1.0:
                last[0] = time.monotonic()
                show_feedback(f.feedback)

        handle = action.send(goal, fb)
        if not handle.accepted:
            raise RuntimeError(f"{name} rejected the goal")
        try:
            return action.checked(handle, timeout)  # a result its server does not send ends the run
        except (Interrupted, TimeoutError, SimulatorFault, NodeExited):
            action.cancel(handle)
            raise

    def close(self):
        self.spinner.close()
        self.node.destroy_node()
        self.rclpy.try_shutdown()


def plan_goal(scene, mode, seed, time_limit):
    from contact_aware_msgs.action import PlanReach

    g = PlanReach.Goal(mode=mode, time_limit=float(time_limit), optimize_goal=True, seed=int(seed))
    g.target_pose.header.frame_id = "panda_link0"
    p, o = scene.goal.position, scene.goal.orientation
    g.target_pose.pose.position.x, g.target_pose.pose.position.y, g.target_pose.pose.position.z = map(float, p)
    (g.target_pose.pose.orientation.x, g.target_pose.pose.orientation.y, g.target_pose.pose.orientation.z,
     g.target_pose.pose.orientation.w) = map(float, o)
    return g


def _check_bag(procs, run_dir) -> tuple[int, str]:
    """(messages in the run's bag, '' or why the bag fails the run): a recorder that failed to
    record a topic, or a bag without messages, fails the run."""
    from . import bag

    rec = next((p for p in procs if p.name == "recorder"), None)
    if rec is None:
        return 0, "the recorder did not start"
    try:
        n = bag.summary(run_dir)["messages"]
    except (bag.BagError, OSError) as e:
        return 0, f"the run's bag cannot be read: {e}"
    if rec.proc.returncode:
        lines = [l for l in rec.output.splitlines() if "FAILED" in l or "cannot record" in l or "error" in l.lower()]
        return n, f"the recorder exited with status {rec.proc.returncode}: " + (lines[-1] if lines else rec.output[-300:])
    if n == 0:
        return 0, f"the run's bag in {run_dir} holds no messages"
    return n, ""


def stiffness_confidence_error(z) -> str:
    """Why ``--stiffness-confidence z`` is refused ('' when it is valid): the demo's and the
    trials' one check, so that the trials refuse it before their first run starts a demo."""
    if z is not None and not (z >= 0 and math.isfinite(z)):
        return f"--stiffness-confidence must be a finite number >= 0, got {z}"
    return ""


def add_estimator_options(ap, prefix=""):
    """``--stiffness-regression`` and ``--stiffness-variance``: the demo's, and the trials' that
    pass them on (``prefix`` begins their help)."""
    ap.add_argument("--stiffness-regression", default=None, choices=list(REGRESSIONS),
                    help=prefix + "the stiffness estimator's regression (compliance: the paper's RLS form; force: "
                                  "RLS on the force change); default: the parameters file's")
    ap.add_argument("--stiffness-variance", default=None, choices=list(VARIANCES),
                    help=prefix + "the stiffness estimator's variance (mean: of the window's estimate; sample: of "
                                  "one sample); default: the parameters file's")


def estimator_overrides(a) -> dict:
    """The stiffness estimator's parameters that ``--stiffness-regression`` and
    ``--stiffness-variance`` set (only those given)."""
    return {name: value for name, value in (("regression", a.stiffness_regression),
                                            ("variance", a.stiffness_variance)) if value is not None}


def start_processes(a, scene, run_dir):
    """Every node gets the parameters file and, as -p overrides, only what the options set."""
    sim_time = a.mode == "lockstep"
    procs = [NodeProcess("contact_aware_bringup.record",
                         {"output": str(run_dir), "use_sim_time": sim_time},
                         name="recorder", log_path=run_dir / "recorder.log")]
    pp = {}  # the planner needs no clock (its trajectory has the start state's stamp)
    impact_distance = (None if a.impact_distance is None else
                       [a.impact_distance, a.impact_distance, 0.01 if a.impact_distance else 0.0])
    for name, value in (("scene", a.scene_option), ("collision_margin", a.collision_margin),
                        ("velocity_scale", a.velocity_scale), ("impact_distance", impact_distance),
                        ("impact_force", a.force_limit_option), ("band_force_limit", a.force_limit_option)):
        if value is not None:
            pp[name] = value
    procs.append(NodeProcess("contact_aware_planning.planner_node", pp, name="planner",
                             log_path=run_dir / "planner.log", params_file=a.params_path))
    frames = ({"frames_dir": str(run_dir / "report" / "frames"), "frame_period": a.frame_period}
              if a.frame_period > 0 else {})
    cp = {name: value for name, value in (("impact_distance", impact_distance),
                                          ("stiffness_confidence", a.stiffness_confidence)) if value is not None}
    procs += start_stack(a.scene_option, mode=a.mode, law=a.law_option, force_limit=a.force_limit_option,
                         log_dir=run_dir, sim_params=frames, params_file=a.params_path, sensing=a.sensing,
                         container=a.container, controller_params=cp or None,
                         estimator_params=estimator_overrides(a) or None)
    return procs


def run(a, stop: threading.Event) -> int:
    from contact_aware_msgs.action import ExecuteTrajectory, PlanReach

    scene = load_scene(a.scene)
    run_dir = Path(a.run_dir) if a.run_dir else Path(a.out) / datetime.now().strftime("%Y%m%d-%H%M%S")
    run_dir.mkdir(parents=True, exist_ok=True)
    summary = {"scene": scene.name, "sim_mode": a.mode, "law": a.law, "sensing": a.sensing,
               "force_limit": a.force_limit,
               "goal_position": [float(v) for v in scene.goal.position], "run_dir": str(run_dir),
               "bag": str(run_dir), "interrupted": False}

    def say(*m):
        try:
            print("[demo]", *m, flush=True)
        except BrokenPipeError:  # the reader went away (make demo | head): stop as on Ctrl-C
            sys.stdout = open(os.devnull, "w")
            stop.set()
    say(f"run directory {run_dir}; starting simulator ({a.mode}, scene {scene.name}), "
        + ("contact localiser, " if a.sensing == "torque" else "") + "estimator, "
        f"controller (f_max {a.force_limit} N), planner and recorder")
    procs = []
    client = None
    t0 = time.monotonic()
    try:
        client = DemoClient(stop)
        procs = start_processes(a, scene, run_dir)
        client.procs = procs
        if not client.wait(lambda: client.pose is not None, 120):
            raise TimeoutError("timed out after 120 s waiting for the simulator's first state")
        say(f"simulator up after {time.monotonic() - t0:.1f} s; end-effector at {np.round(client.pose, 3).tolist()}")

        # the actions' feedback is recorded only once the recorder has discovered the topics,
        # which appear when the planner and the controller's goal receiver are up
        watched = (ri.JOINT_STATES, ri.SIM_CONTACTS, f"{ri.PLAN_REACH}/_action/feedback",
                   f"{ri.EXECUTE_TRAJECTORY}/_action/feedback")
        if not client.wait(lambda: all(client.recording(t) for t in watched), 120):
            missing = [t for t in watched if not client.recording(t)]
            raise TimeoutError(f"timed out after 120 s waiting for the recorder to subscribe to {missing}")
        mode = PLAN_MODES[a.plan_mode]
        say(f"planning to {np.round(scene.goal.position, 3).tolist()} in mode {MODE_NAMES[mode]} "
            f"(time limit {a.time_limit:.0f} s, seed {a.seed})")
        pr = client.run_action(
            PlanReach, ri.PLAN_REACH, plan_goal(scene, mode, a.seed, a.time_limit),
            a.time_limit + 120,
            lambda f: say(f"  planning: {f.stage}, {f.iterations} iterations, tree {f.tree_size}, "
                          f"{f.elapsed:.1f} s"))
        traj = pr.trajectory
        ok = pr.error_code == PlanReach.Result.SUCCESS
        summary["plan"] = {"error_code": int(pr.error_code), "message": pr.message,
                           "mode": MODE_NAMES.get(pr.mode, str(pr.mode)) if ok else "-",
                           "planning_time": pr.planning_time, "path_cost": pr.path_cost,
                           "max_band_stretch": pr.max_band_stretch, "points": len(traj.points),
                           "duration": ri.seconds_from_stamp(traj.points[-1].time_from_start) if traj.points else 0.0}
        say(f"plan: {pr.message} in {pr.planning_time:.2f} s, mode {summary['plan']['mode']}, "
            f"{len(traj.points)} points over {summary['plan']['duration']:.1f} s, "
            f"max band stretch {pr.max_band_stretch:.3f} of L_max")
        if ok:
            say("executing with the contact-aware controller")
            er = client.run_action(
                ExecuteTrajectory, ri.EXECUTE_TRAJECTORY,
                ExecuteTrajectory.Goal(trajectory=traj, force_limit=float(a.force_limit)),
                summary["plan"]["duration"] * 20 + 300,
                lambda f: say(f"  executing: {100 * f.progress:5.1f} %, tracking error {f.tracking_error:.4f} rad, "
                              f"max contact force {f.max_contact_force:.2f} N"))
            summary["execution"] = {"error_code": int(er.error_code), "message": er.message,
                                    "final_joint_error": er.final_error,
                                    "controller_max_contact_force": er.max_contact_force, "duration": er.duration,
                                    "limit_violated": bool(er.limit_violated), "qp_failures": int(er.qp_failures)}
            say(f"execution: {er.message or er.error_code} after {er.duration:.1f} s, final joint error "
                f"{er.final_error:.4f} rad")
        time.sleep(1.0)  # let the last states (held, after a failed plan) reach the monitor and the recorder
    except Interrupted:
        summary["interrupted"] = True
        say("interrupted: cancelling and stopping every process")
    except (TimeoutError, RuntimeError) as e:
        summary["error"] = str(e)
        say(f"failed: {e}")
    finally:
        if client is not None:
            with client.lock:
                summary["peak_forces"] = dict(sorted(client.peaks.items()))
            summary["sim_fault"] = client.fault
            if client.pose is not None:
                summary["final_position"] = client.pose.tolist()
                summary["final_error"] = float(np.linalg.norm(client.pose - scene.goal.position))
        stop_stack(procs)  # the simulator first, the recorder last: the bag holds the whole run
        if client is not None:
            client.close()
    for p in procs:
        line = next((l for l in p.output.splitlines() if "summary:" in l or "[mcap_recorder] wrote" in l), "")
        if line:  # the simulator's in full (the loop's timing), the others' first 300 characters
            say(f"{p.name}: {line.split('] ', 1)[-1][:None if p.name == 'sim' else 300]}")
    summary["wall_time"] = time.monotonic() - t0
    summary["bag_messages"], bag_error = _check_bag(procs, run_dir)
    if bag_error:
        summary["bag_error"] = bag_error
        say(f"failed: {bag_error}")
    peak = max(summary.get("peak_forces", {}).values(), default=0.0)
    summary["peak_force"] = peak
    summary["success"] = bool(
        not summary["interrupted"] and not summary.get("sim_fault") and summary.get("plan", {}).get("error_code") == 0
        and summary.get("execution", {}).get("error_code") == 0
        and summary.get("final_error", math.inf) < GOAL_TOLERANCE_M and peak <= FORCE_TOLERANCE * a.force_limit
        and not bag_error)
    if not a.no_report and summary["bag_messages"]:
        from .report import make_report

        try:
            rep = make_report(run_dir, run_dir / "report", scene=a.scene)
            summary["report"] = {"dir": str(run_dir / "report"), "files": rep["files"],
                                 "bag_peak_force": rep["peak_force"], "bag_final_error": rep.get("final_error")}
            say(f"report: {len(rep['files'])} files in {run_dir / 'report'}")
        except Exception as e:  # noqa: BLE001 - the run's summary must still be written
            summary["report"] = {"error": repr(e)}
            say(f"report failed: {e!r}")
    (run_dir / "summary.json").write_text(json.dumps(summary, indent=2, default=float))
    plan = summary.get("plan", {})
    say("summary: " + ", ".join([
        f"success {summary['success']}",
        f"plan {plan.get('message', 'none')} ({plan.get('planning_time', 0.0):.2f} s, mode {plan.get('mode', '-')})",
        f"execution {summary.get('execution', {}).get('message', 'none')}",
        f"peak contact force {peak:.2f} N against f_max {a.force_limit:.1f} N",
        f"final end-effector error {1000 * summary.get('final_error', math.nan):.1f} mm",
        f"wall time {summary['wall_time']:.0f} s"]))
    for k, f in summary.get("peak_forces", {}).items():
        say(f"  peak {k}: {f:.2f} N")
    say(f"bag {summary['bag']}; summary {run_dir / 'summary.json'}")
    return 0 if summary["success"] else (130 if summary["interrupted"] else 1)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--mode", default="lockstep", choices=["lockstep", "realtime"],
                    help="simulator timing (lockstep: reproducible on any machine)")
    ap.add_argument("--params-file", default="stowing",
                    help="the nodes' parameters (a config/params name or a path): the tuned demo by default")
    ap.add_argument("--scene", default=None, help="scene (name or file); default: the parameters file's")
    ap.add_argument("--plan-mode", default="below", choices=sorted(PLAN_MODES),
                    help="which side of the bands the arm goes (any: the cheaper of the feasible modes)")
    ap.add_argument("--force-limit", type=float, default=None, help="f_max, N; default: the parameters file's")
    ap.add_argument("--seed", type=int, default=0, help="planner seed")
    ap.add_argument("--sensing", default="skin", choices=["skin", "torque"],
                    help="skin: the simulator's contacts as a perfect tactile skin; torque: contacts localised "
                         "from the joint torques (contact_localizer), no ground truth in the loop")
    ap.add_argument("--container", action="store_true",
                    help="the estimator and the controller in one process, one executor (control_container)")
    ap.add_argument("--time-limit", type=float, default=30.0, help="planning time limit, s")
    ap.add_argument("--collision-margin", type=float, default=None,
                    help="planner clearance to the nominal cabinet, m (covers its pose error)")
    ap.add_argument("--impact-distance", type=float, default=None,
                    help="cabinet pose uncertainty in x and y, m: robot points that may touch the real cabinet "
                         "move at the impact-safe speed for f_max (0: off)")
    ap.add_argument("--velocity-scale", type=float, default=None, help="fraction of the joint velocity limits")
    ap.add_argument("--stiffness-confidence", type=float, default=None,
                    help="z of the stiff end K + z sd(K) with which the QP bounds a contact's force (0: the "
                         "estimate itself); default: the parameters file's")
    add_estimator_options(ap)
    ap.add_argument("--law", default=None, choices=["qp", "plain", "nullspace"],
                    help="control law (plain: joint impedance tracking, the baseline)")
    ap.add_argument("--frame-period", type=float, default=1.0,
                    help="simulated s between rendered frames (0: no frames)")
    ap.add_argument("--out", default="runs", help="parent directory of the run directories")
    ap.add_argument("--run-dir", default=None, help="exact run directory (default: OUT/<date-time>)")
    ap.add_argument("--no-report", action="store_true")
    a = ap.parse_args(argv)
    for name in ("force_limit", "time_limit", "velocity_scale"):
        v = getattr(a, name)
        if v is not None and not (v > 0 and math.isfinite(v)):
            ap.error(f"--{name.replace('_', '-')} must be a positive number, got {v}")
    if not (a.frame_period >= 0 and math.isfinite(a.frame_period)):
        ap.error(f"--frame-period must be >= 0, got {a.frame_period}")
    if a.collision_margin is not None and not (0.0 <= a.collision_margin < 0.2):
        ap.error(f"--collision-margin must be in [0, 0.2) m, got {a.collision_margin}")
    if why := stiffness_confidence_error(a.stiffness_confidence):
        ap.error(why)
    if a.velocity_scale is not None and a.velocity_scale > 1.0:
        ap.error(f"--velocity-scale must be at most 1 (the joint velocity limits), got {a.velocity_scale}")
    if a.run_dir and holds_bag(a.run_dir):  # the recorder would refuse it after every node started
        ap.error(f"--run-dir {a.run_dir} already holds a bag: choose another run directory")
    try:
        a.params_path, params = load_params_file(a.params_file)
        # what was given is passed on as an override; the demo itself needs the effective values
        a.scene_option, a.force_limit_option, a.law_option = a.scene, a.force_limit, a.law
        a.scene = a.scene or effective(params, "contact_aware_planner", "scene", "contact_aware_planning", "planner")
        a.force_limit = a.force_limit or float(effective(params, "contact_aware_controller", "force_limit",
                                                         "contact_aware_control", "controller"))
        a.law = a.law or effective(params, "contact_aware_controller", "law", "contact_aware_control", "controller")
        load_scene(a.scene)  # a broken scene is an error before any process starts
    except ConfigError as e:
        print(f"demo: {e}", file=sys.stderr)
        return 2
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    return run(a, stop)


if __name__ == "__main__":
    sys.exit(main())
