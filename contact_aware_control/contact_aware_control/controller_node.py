"""contact_aware_controller: one control tick per /franka/joint_states message.

read (joint state, latest estimated contacts) -> update (control law) -> write (joint position
command on /joint_impedance_controller/commands), as in ros2_control. Tracks trajectories sent
on the ExecuteTrajectory action, interpolated in the time of the joint-state stamps (simulation
time in lockstep). Publishes ControllerStatus every ``status_decimation`` ticks.

Watchdog: a joint state whose stamp is older than ``state_timeout`` (node clock), no contact
estimate yet, contacts older than ``contacts_timeout`` relative to the state, or a contact
estimate that ``contact_input.admit`` rejects make the controller hold its last command and
report HOLDING with the reason; the trajectory clock pauses meanwhile (``ControllerCore``). A
goal held so for ``hold_timeout`` s ends with FAULT and the reason ("held ... for lack of valid
inputs: no contact information ..."). A joint state with wrong names or a non-finite value is
ignored (no command is sent for it). The command never leaves the joint limits or jumps more
than the per-tick step bound. When a goal ends is decided by ``goal_monitor.GoalMonitor``.
"""
from __future__ import annotations

import math
import sys
import time
from pathlib import Path

from contact_aware_common.ros_interface import ensure_local_discovery

ensure_local_discovery()

import numpy as np  # noqa: E402
from rclpy.node import Node  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray  # noqa: E402

from contact_aware_msgs.action import ExecuteTrajectory  # noqa: E402
from contact_aware_msgs.msg import ContactArray, ControllerStatus  # noqa: E402
from contact_aware_common import ros_interface as ri  # noqa: E402
from contact_aware_common import parameters  # noqa: E402
from contact_aware_common.config import ConfigError, load_robot, load_scene_for  # noqa: E402

from .contact_input import ContactLimits, admit  # noqa: E402
from .controller import ControllerCore  # noqa: E402
from .goal_monitor import GoalMonitor, MonitorConfig, ee_distance_to  # noqa: E402
from .goal_receiver import GoalLink  # noqa: E402
from .ros_conversions import contacts_from_msg  # noqa: E402
from .trajectory import TrajectoryError, validate_trajectory  # noqa: E402

R = ExecuteTrajectory.Result

SCHEMA = Path(__file__).resolve().parent / "params" / "controller.yaml"


class _Goal:
    """An accepted goal: its id (in the goal receiver), its validated trajectory and, once
    started, its monitor."""

    def __init__(self, goal_id, traj, f_max, tol):
        self.goal_id, self.traj, self.f_max, self.tol = goal_id, traj, f_max, tol
        self.monitor: GoalMonitor | None = None
        self.cancel_requested = False


class ControllerNode(Node):
    def __init__(self):
        super().__init__("contact_aware_controller")
        v = parameters.declare_from(self, SCHEMA)  # params/controller.yaml: types, ranges, read-only
        gp = lambda n: getattr(v, n)  # noqa: E731
        self.robot = load_robot(gp("robot"))
        self.f_max = float(gp("force_limit"))
        law = gp("law")
        kw = {"f_desired": float(gp("nullspace_force"))} if law == "nullspace" else {}
        impact = None
        if gp("scene"):  # the impact bound near the scene's nominal cabinet (impact_bound)
            impact = {"scene": load_scene_for(self.robot, gp("scene")), "impact_distance": [float(x) for x in gp("impact_distance")],
                      "impact_impedance": float(gp("impact_impedance")),
                      "brake_time": float(gp("impact_brake_time")), "zone": float(gp("impact_zone"))}
        self.core = ControllerCore(self.robot, law=law, f_max=self.f_max,
                                   velocity_scale=float(gp("velocity_scale")), eps=float(gp("eps")),
                                   force_margin=float(gp("force_margin")),
                                   velocity_feedforward=bool(gp("velocity_feedforward")),
                                   restricted_link_force=float(gp("restricted_link_force")),
                                   stiffness_confidence=float(gp("stiffness_confidence")),
                                   band_load_bound=bool(gp("band_load_bound")), impact_bound=impact, **kw)
        try:
            self.monitor_config = MonitorConfig(
                goal_tolerance=float(gp("goal_tolerance")), position_tolerance=float(gp("position_tolerance")),
                force_tolerance=float(gp("force_tolerance")),
                stuck_time=float(gp("stuck_time")), settle_timeout=float(gp("settle_timeout")),
                max_qp_failures=int(gp("max_qp_failures")), hold_timeout=float(gp("hold_timeout")))
        except ValueError as e:
            raise ConfigError(str(e)) from None
        self.tol = self.monitor_config.goal_tolerance
        self.state_timeout = float(gp("state_timeout"))
        self.contacts_timeout = float(gp("contacts_timeout"))
        self.status_every = max(1, int(gp("status_decimation")))

        try:
            self.limits = ContactLimits(float(gp("max_contact_force")), float(gp("max_contact_distance")),
                                        int(gp("max_contacts")))
        except ValueError as e:
            raise ConfigError(str(e)) from None
        self.links = self.core.model.body_frames

        # One single-threaded executor: a two-thread executor with separate callback groups for
        # the tick and the goals was tried and made the lockstep tick 2-3 times slower and
        # changed which contact message a state is paired with (README, "Known weaknesses").
        self.pub_cmd = ri.publisher(self, Float64MultiArray, ri.COMMANDS, ri.COMMAND_QOS)
        self.cmd_msg = ri.command_message(self.robot.n)  # refilled and published at every tick
        self.pub_status = ri.publisher(self, ControllerStatus, ri.CONTROLLER_STATUS, ri.STATE_PUB_QOS)
        ri.subscription(self, JointState, ri.JOINT_STATES, self._on_state, ri.STATE_SUB_QOS)
        sub = ri.subscription(self, ContactArray, ri.CONTACTS_ESTIMATED, self._on_contacts, ri.STATE_SUB_QOS)
        self.contacts_topic = sub.topic_name  # after remapping
        # the action server runs in a child process (goal_receiver): converting a large goal
        # message holds the GIL for seconds, which would stall the tick
        try:
            action_name = self.resolve_topic_name(ri.EXECUTE_TRAJECTORY)
        except Exception:  # noqa: BLE001 - older rclpy: no remapping of the action's name
            action_name = ri.EXECUTE_TRAJECTORY
        self.goals = GoalLink(action_name, prepare=self._prepare_goal)
        self.rejected_contacts = 0   # ticks held because a contact estimate was rejected
        self.clamped_contacts = 0    # contact values clamped
        self.merged_contacts = 0     # contacts merged into others
        self.contacts_msg = None
        self.input_note = ""         # the last clamp or merge of the contact input, for the status
        self.goal: _Goal | None = None
        self.pending = []
        self.ticks = 0
        self.late_ticks = 0
        # QP ticks (control_qp.QPResult): solved with a soft row in use (the hard rows f' >= 0
        # and f' <= max(f, f_max) contradicted the contact model), whose first solve did not
        # succeed (the retry ran), with a solve that ended PRIMAL_INFEASIBLE, and whose law failed
        # (held at the measured state: the goal monitor's QP failures)
        self.relaxed_ticks = self.retried_ticks = self.infeasible_ticks = self.failed_ticks = 0
        self.bad_states = 0
        self.last_q = None
        self.last_t = None
        self.mode = ControllerStatus.MODE_IDLE
        self.message = ""
        self.contact_age_hist = {}
        ib = self.core.impact_bound
        self.get_logger().info(
            f"contact-aware controller ({law}) for {self.robot.name}, force limit {self.f_max} N, "
            + (f"stiffness at K + {float(gp('stiffness_confidence')):g} sd(K), " if law == "qp" else "")
            + (f"impact bound near the cabinet of scene '{gp('scene')}' ({len(ib.box_names)} boxes, "
               f"uncertainty {ib.infl.tolist()} m, {1000 * ib.v_impact(self.f_max):.0f} mm/s at f_max)"
               if ib is not None else "no impact bound"))

    # ----------------------------------------------------------------- inputs
    def _on_contacts(self, msg):
        self.contacts_msg = msg

    def _on_state(self, msg):
        t_in = time.perf_counter()
        q = ri.joint_positions(msg, self.robot.joint_names)
        if q is None:
            self.bad_states += 1
            self.get_logger().warning("ignoring a joint state with wrong names or non-finite values",
                                      throttle_duration_sec=1.0)
            return
        t = ri.seconds_from_stamp(msg.header.stamp)
        now = self.get_clock().now().nanoseconds * 1e-9
        hold = ""
        if now - t > self.state_timeout:
            hold = f"stale joint state ({now - t:.3f} s old)"
        contacts = None
        cm = self.contacts_msg
        if cm is None:
            hold = hold or f"no contact information yet (nothing received on {self.contacts_topic})"
        elif t - ri.seconds_from_stamp(cm.header.stamp) > self.contacts_timeout:
            hold = hold or f"stale contacts ({t - ri.seconds_from_stamp(cm.header.stamp):.3f} s old)"
        else:
            age = int(round((t - ri.seconds_from_stamp(cm.header.stamp)) * 1000))
            self.contact_age_hist[age] = self.contact_age_hist.get(age, 0) + 1
            adm = admit(contacts_from_msg(cm), self.links, self.limits)
            if adm.contacts is None:
                self.rejected_contacts += 1
                hold = hold or f"contact estimate rejected: {adm.rejected}"
                self.get_logger().warning(f"holding: contact estimate rejected ({adm.rejected}); "
                                          f"{self.rejected_contacts} ticks so far", throttle_duration_sec=1.0)
            else:
                contacts = adm.contacts
                if adm.clamped or adm.merged:
                    self.clamped_contacts += len(adm.clamped)
                    self.merged_contacts += adm.merged
                    note = "; ".join(adm.clamped[:2] + ([f"{adm.merged} contacts merged"] if adm.merged else []))
                    self.input_note = note
                    self.get_logger().warning(f"contact estimate adjusted: {note} ({self.clamped_contacts} "
                                              f"clamped, {self.merged_contacts} merged so far)",
                                              throttle_duration_sec=1.0)
        out = self.core.tick(t, q, contacts, hold,
                             contacts_time=ri.seconds_from_stamp(cm.header.stamp) if contacts else None)
        self.pub_cmd.publish(ri.fill_command(self.cmd_msg, out.q_cmd.tolist(), msg.header.stamp))  # names the state
        dt = time.perf_counter() - t_in
        self.ticks += 1
        if dt > 1e-3:
            self.late_ticks += 1
        self.relaxed_ticks += out.result.relaxed
        self.retried_ticks += out.result.retried
        self.infeasible_ticks += out.result.infeasible
        self.failed_ticks += out.law_failed(hold)
        self.last_q, self.last_t = q, t
        self.mode = (ControllerStatus.MODE_HOLDING if out.held and hold else
                     ControllerStatus.MODE_TRACKING if self.goal is not None else ControllerStatus.MODE_IDLE)
        self.message = out.reason or self.input_note
        self.input_note = ""
        self._receive_goals()
        self._start_pending(t, q)
        self._goal_step(t, q, out, hold)
        if self.ticks % self.status_every == 0:
            self._publish_status(msg.header.stamp, q, out, dt)

    def _publish_status(self, stamp, q, out, dt):
        s = ControllerStatus()
        s.header.stamp = stamp
        s.mode, s.message = self.mode, self.message
        s.q, s.q_ref, s.q_cmd = q.tolist(), [float(v) for v in out.q_ref], out.q_cmd.tolist()
        s.contact_forces = [float(f) for f in out.contact_forces]
        s.predicted_forces = [float(f) for f in out.result.f_pred]
        s.max_contact_force = float(max(out.contact_forces, default=0.0))
        s.force_limit = self.core.f_max
        s.tracking_error = float(np.linalg.norm(out.q_ref - q))
        s.qp_solve_time = float(out.result.solve_time)
        s.tick_compute_time = float(dt)
        s.ticks, s.late_ticks = self.ticks, self.late_ticks
        for k in ri.QP_TICKS:
            setattr(s, k, getattr(self, k))
        s.qp_status = int(out.result.status)
        self.pub_status.publish(s)

    # ----------------------------------------------------------------- action
    def _prepare_goal(self, event):
        """On the goal receiver's reader thread, off the tick: validates a goal's flat arrays
        (vectorised) against the newest joint state; returns ("goal", _Goal) for the tick, or
        sends the rejection and returns None."""
        _, gid, names, times, positions, force_limit, goal_tolerance = event
        q_now = self.last_q
        if q_now is None:
            self.goals.result(gid, error_code=R.FAULT, message="no joint state received yet")
            return None
        try:
            traj = validate_trajectory(names, times, positions, self.robot, q_now=q_now)
        except TrajectoryError as e:
            self.goals.result(gid, error_code=R.INVALID_GOAL, message=str(e))
            return None
        f_max = force_limit if force_limit > 0 else self.f_max
        if not math.isfinite(f_max):
            self.goals.result(gid, error_code=R.INVALID_GOAL, message="force_limit is not finite")
            return None
        return ("goal", _Goal(gid, traj, f_max, goal_tolerance if goal_tolerance > 0 else self.tol))

    def _receive_goals(self):
        """Prepared goals and cancel requests from the goal receiver, queued for the next start."""
        for event in self.goals.poll():
            if event[0] == "cancel":
                gid = event[1]
                if self.goal is not None and self.goal.goal_id == gid:
                    self.goal.cancel_requested = True
                for g in [g for g in self.pending if g.goal_id == gid]:
                    self.pending.remove(g)
                    self.goals.result(gid, error_code=R.CANCELED, message="canceled before it started")
            else:
                self.pending.append(event[1])

    def _start_pending(self, t, q):
        if not self.pending:
            return
        g = self.pending.pop(-1)
        while self.pending:  # superseded before they started
            old = self.pending.pop(0)
            self.goals.result(old.goal_id, error_code=R.CANCELED, message="preempted by a new goal before it started")
        if self.goal is not None:  # preempt
            self._finish(R.CANCELED, "preempted by a new goal", t=t)
        g.monitor = GoalMonitor(g.traj.goal, g.traj.duration, g.f_max, q, t, self.monitor_config,
                                goal_tolerance=g.tol, ee_distance=ee_distance_to(self.core.model, g.traj.goal))
        self.core.f_max = g.f_max
        self.core.start(g.traj, t)
        self.goal = g

    def _goal_step(self, t, q, out, hold):
        g = self.goal
        if g is None:
            return
        if g.cancel_requested:
            self._finish(R.CANCELED, "canceled", t=t)
            return
        outcome = g.monitor.step(t, self.core.trajectory_time(), q, out, hold, elapsed=self.core.goal_time())
        if outcome is not None:
            self._finish(getattr(R, outcome.code), outcome.message, t=t, outcome=outcome)
            return
        if self.ticks % 20 == 0:
            self.goals.feedback(g.goal_id, progress=g.monitor.progress, tracking_error=g.monitor.tracking_error,
                                max_contact_force=float(g.monitor.max_force))

    def _finish(self, code, message, *, t, outcome=None):
        g = self.goal
        self.goal = None
        # a goal that reached its end holds at the goal; any other holds where the arm is
        # (ControllerCore.stop_tracking): blocked in a contact, the reference lies inside it
        self.core.stop_tracking(None if code == R.SUCCESS else self.last_q)
        o = outcome or g.monitor.end("CANCELED", message, float(np.abs(self.last_q - g.traj.goal).max()), t)
        self.goals.result(g.goal_id, error_code=int(code), message=message, final_error=o.final_error,
                          max_contact_force=o.max_contact_force, duration=o.duration,
                          limit_violated=o.limit_violated, qp_failures=o.qp_failures)


def _report(node):
    node.goals.close()
    ages = ", ".join(f"{k} ms: {v}" for k, v in sorted(node.contact_age_hist.items()))
    print(f"[contact_aware_controller] {node.ticks} ticks, {node.late_ticks} late (> 1 ms), "
          f"QP: {node.relaxed_ticks} solved with a soft row in use (f' >= 0 or the cap), {node.retried_ticks} retried, "
          f"{node.infeasible_ticks} with a PRIMAL_INFEASIBLE solve, {node.failed_ticks} failed (held); "
          f"{node.bad_states} bad states, {node.rejected_contacts} ticks with rejected contacts, "
          f"{node.clamped_contacts} clamped and {node.merged_contacts} merged contact values; "
          f"contact age at tick: {ages}", flush=True)


def main(args=None):
    return ri.run_node(ControllerNode, "contact_aware_controller", on_exit=_report, args=args, wait_loop=True)

if __name__ == "__main__":
    sys.exit(main())
