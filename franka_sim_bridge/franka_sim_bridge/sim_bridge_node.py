"""franka_sim_bridge: MuJoCo Franka simulator speaking the franka_ros2 driver's topics.

Publishes (README, "The simulator node") ``/franka/joint_states`` every physics step, ``/joint_states``
at ``viewer_rate``, external joint torques, external wrench and end-effector pose, the
ground-truth ``/sim/contacts`` (with the true normal stiffness of each contact: ``inf`` for the
cabinet, the string model of ``FrankaSim.band_stiffness`` for a band), ``/sim/bands`` (length,
rest length, L_max and tension of each band, at ``aux_rate``), and ``/clock`` in lockstep mode.
With ``frames_dir`` it writes a rendered PNG every ``frame_period`` simulated seconds. Subscribes to the
joint position command ``/joint_impedance_controller/commands`` (7 values, joint order); a
malformed command is logged, counted and ignored (the last valid command is kept).

Modes (parameter ``mode``):

* ``realtime``: one physics step per 1/rate s of wall clock, like the robot. A state is stamped
  with the wall clock at which the stepping started (or last resynchronised) plus the simulated
  time since, so that stamps advance with the physics: a simulator that falls behind real time
  must not stamp its states with a clock that runs ahead of its physics, or a controller whose
  trajectory clock follows the stamps drives the arm faster than planned (a demo at 0.4 of real
  time hit the bay floor at 141-190 N with wall-clock stamps). Late steps (finished after their
  deadline) are counted; a simulator more than 20 periods behind resynchronises: the wall time
  it did not simulate is counted (``resyncs``, ``unsimulated``) and the stamps jump to the wall
  clock, a gap that the controller's clock does not follow (``controller.MAX_CLOCK_STEP``).
* ``lockstep``: stamps use simulation time and ``/clock`` is published. After publishing the
  state of step k the simulator waits until a command arrives (or ``lockstep_timeout`` of wall
  time passed, counted) and then steps, so a closed loop is reproducible on any machine. With
  ``lockstep_wait_first_command`` it does not advance before the first command arrives
  (republishing the initial state every ``lockstep_timeout``). With ``lockstep_idle_period``
  > 0, a step takes at least that much wall time while no goal of ``idle_action`` (the
  controller's ExecuteTrajectory) is accepted or executing, read from the action's
  ``_action/status`` topic: the arm holds, and a lockstep run's simulated result does not
  depend on wall time, so only the wall time changes; the loop's nodes then use a fraction of
  the cores the planner needs (a robot's clock does not wait, so realtime mode never paces).

Physics runs ``substeps`` steps per control period (0: enough for the stiffest band, see
``simulator.stable_substeps``); contact forces and external torques are the period's means. A
physics instability is a fault: the arm is stopped at its last good state, commands are ignored,
the fault (with the body that went unstable) is logged and published once on ``/sim/fault``
(``std_msgs/String``, reliable, transient local), and the node keeps publishing the stopped
state, never a NaN.

The communication reflex (realtime only, ``communication_reflex_periods``, default 20): a Franka
stops with ``communication_constraints_violation`` when its control loop misses too many
commands in a row. Here, when that many consecutive control periods (steps on time: those by
which a late simulator catches up do not count) pass without a new command while a trajectory
is being tracked (the last command moved the target by more than ``TRACKING_STEP``: a controller
that holds a constant target loses nothing by a late command), the arm is stopped the same way as on a
physics fault and the fault is published on ``/sim/fault``, named as the robot names it.
Lockstep waits for every command, so it has no such reflex.

The node logs a summary on shutdown: steps, simulated time, real-time factor, late steps,
lockstep timeouts, rejected commands, physics instabilities, reflex stops, and the latency from
each joint state to its own command: a command names the state it answers (the stamp in its
layout label, ``ros_interface.fill_command``, as the controller sends it), and the share of
states answered within 1 ms counts each state's own answer. A command that does not say is
applied as any other but gives no latency (pairing it with the last state published before it
would count a late answer to one state as a quick answer to the next).
"""
from __future__ import annotations

import sys
import threading
import time
from collections import OrderedDict
from pathlib import Path

import numpy as np

from contact_aware_common.ros_interface import ensure_local_discovery

ensure_local_discovery()

import rclpy  # noqa: E402
from action_msgs.msg import GoalStatus, GoalStatusArray  # noqa: E402
from geometry_msgs.msg import PoseStamped, WrenchStamped  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.qos import qos_profile_action_status_default  # noqa: E402
from rosgraph_msgs.msg import Clock  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import Float64MultiArray, String  # noqa: E402

from contact_aware_msgs.msg import BandArray, Contact, ContactArray  # noqa: E402

from contact_aware_common import ros_interface as ri  # noqa: E402
from contact_aware_common import parameters  # noqa: E402
from contact_aware_common.config import ConfigError, load_robot, load_scene  # noqa: E402
from contact_aware_common.wait_loop import spin_subscriptions  # noqa: E402
from .simulator import CommandError, FrankaSim  # noqa: E402

SCHEMA = Path(__file__).resolve().parent / "params" / "sim_bridge.yaml"
TRACKING_STEP = 1e-6  # rad: a command that moves the target by more is tracking (the reflex)
BUSY_STATUSES = (GoalStatus.STATUS_ACCEPTED, GoalStatus.STATUS_EXECUTING, GoalStatus.STATUS_CANCELING)


class SimBridgeNode(Node):
    def __init__(self, **kwargs):
        super().__init__("franka_sim_bridge", **kwargs)
        v = parameters.declare_from(self, SCHEMA)  # params/sim_bridge.yaml: types, ranges, read-only
        gp = lambda n: getattr(v, n)  # noqa: E731

        scene_name = gp("scene")
        scene = load_scene(scene_name) if scene_name else None
        robot = load_robot(gp("robot") or (scene.robot if scene else "panda"))
        self.mode = gp("mode")
        rate = float(gp("rate"))
        self.dt = 1.0 / rate
        home, bias = list(gp("home")), list(gp("torque_bias"))
        for name, values in (("home", home), ("torque_bias", bias)):
            if values and len(values) != robot.n:
                raise ConfigError(f"parameter '{name}' must be empty or have {robot.n} values (one per joint "
                                  f"of {robot.name}), got {len(values)}")
        self.sim = FrankaSim(
            robot, scene, apply_pose_error=bool(gp("apply_pose_error")), timestep=self.dt,
            substeps=int(gp("substeps")), torque_bias=bias or None,
            torque_noise_std=None if gp("torque_noise_std") < 0 else float(gp("torque_noise_std")),
            torque_filter_cutoff=None if gp("torque_filter_cutoff") < 0 else float(gp("torque_filter_cutoff")),
            seed=int(gp("seed")), q_init=home or None)
        self.robot = robot
        self.lockstep_timeout = float(gp("lockstep_timeout"))
        self.wait_first = bool(gp("lockstep_wait_first_command"))
        self.idle_period = float(gp("lockstep_idle_period")) if self.mode == "lockstep" else 0.0
        self._busy = False  # a goal of idle_action is accepted or executing
        self.paced_steps = 0
        self.duration = float(gp("duration"))
        self.reflex_periods = int(gp("communication_reflex_periods")) if self.mode == "realtime" else 0
        self._missed = 0  # consecutive control periods without a new command
        self._tracking = False  # the last command moved the target
        self.reflex_stops = 0
        self.viewer_every = max(1, int(round(rate / max(gp("viewer_rate"), 1e-3))))
        self.aux_every = max(1, int(round(rate / max(gp("aux_rate"), 1e-3))))
        self.contacts_every = max(1, int(round(rate / max(gp("contacts_rate"), 1e-3))))

        self.pub_js = ri.publisher(self, JointState, ri.JOINT_STATES, ri.STATE_PUB_QOS)
        self.pub_js_viewer = ri.publisher(self, JointState, ri.JOINT_STATES_MERGED, ri.STATE_PUB_QOS)
        self.pub_tau_ext = ri.publisher(self, JointState, ri.EXTERNAL_TORQUES, ri.BEST_EFFORT_PUB_QOS)
        self.pub_wrench = ri.publisher(self, WrenchStamped, ri.EXTERNAL_WRENCH, ri.BEST_EFFORT_PUB_QOS)
        self.pub_pose = ri.publisher(self, PoseStamped, ri.CURRENT_POSE, ri.STATE_PUB_QOS)
        self.pub_contacts = ri.publisher(self, ContactArray, ri.SIM_CONTACTS, ri.STATE_PUB_QOS)
        self.pub_bands = ri.publisher(self, BandArray, ri.SIM_BANDS, ri.STATE_PUB_QOS)
        self.pub_fault = ri.publisher(self, String, ri.SIM_FAULT, ri.FAULT_QOS)
        self._fault_reported = False
        self.pub_clock = (ri.publisher(self, Clock, ri.CLOCK, ri.CLOCK_QOS)
                          if self.mode == "lockstep" else None)
        ri.subscription(self, Float64MultiArray, ri.COMMANDS, self._on_command, ri.COMMAND_QOS)
        if self.idle_period > 0:
            ri.subscription(self, GoalStatusArray, gp("idle_action").rstrip("/") + "/_action/status",
                            self._on_action_status, qos_profile_action_status_default)

        self._cmd_lock = threading.Lock()
        self._cmd_event = threading.Event()
        self._pending_cmd = None
        self._got_command = False
        self._stop = threading.Event()
        self.steps = 0
        self.late_steps = 0
        self.lockstep_timeouts = 0
        self.step_periods: list[float] = []
        # wall time from a state's publication to the arrival of the command that names it
        # (ri.fill_command), one sample per state
        self.answer_latency: list[float] = []
        self._published: OrderedDict[int, float] = OrderedDict()  # state stamp (ns) -> published at
        self._wall_start = None
        self._stamp_offset = None  # realtime: ns, stamp - simulated time (set at the start and at a resync)
        self.resyncs, self.unsimulated = 0, 0.0  # realtime: resynchronisations, wall time not simulated (s)
        self.finished = threading.Event()

        self.frames = None
        if gp("frames_dir"):
            from .render import FrameWriter

            self.frames = FrameWriter(gp("frames_dir"), float(gp("frame_period")))
        png = gp("render_png")
        if png:
            from .render import render_png

            ok, msg = render_png(self.sim, png)
            (self.get_logger().info if ok else self.get_logger().warning)(msg)
        self.get_logger().info(
            f"{robot.name} in scene '{scene.name if scene else '-'}', mode {self.mode}, "
            f"{rate:.0f} Hz ({self.sim.substeps} physics substeps), holding "
            f"{np.round(self.sim.q_cmd, 3).tolist()}")
        self._thread = threading.Thread(target=self._run, name="sim_loop", daemon=True)

    def start(self):
        self._thread.start()

    # ---------------------------------------------------------------- commands
    def _on_command(self, msg: Float64MultiArray):
        try:
            data = self.sim.validate_command(msg.data)
        except CommandError as e:
            self.get_logger().warning(
                f"rejected command ({self.sim.rejected_commands} so far): {e}; keeping the last valid command",
                throttle_duration_sec=1.0)
            return
        answers = ri.answered_stamp_ns(msg)
        with self._cmd_lock:
            self._pending_cmd = data
            self._got_command = True
            published = self._published.pop(answers, None) if answers is not None else None
            if published is not None and len(self.answer_latency) < 1_000_000:
                self.answer_latency.append(time.perf_counter() - published)
        self._cmd_event.set()

    def _on_action_status(self, msg: GoalStatusArray):
        self._busy = any(s.status in BUSY_STATUSES for s in msg.status_list)

    def _apply_pending(self, count_missed: bool = True):
        """Apply the command that arrived since the last step; a step without one counts as
        missed when ``count_missed`` (the step was on time: the steps by which a late simulator
        catches up come too fast for any controller to answer, and a robot is never late)."""
        with self._cmd_lock:
            cmd, self._pending_cmd = self._pending_cmd, None
        if cmd is None:
            self._missed += count_missed
            return
        self._missed = 0
        # the target moves: more than a solver's rounding (a holding QP's command wanders by
        # ~1e-9 rad; tracking at 0.2 of the velocity limits moves ~4e-4 rad per period)
        self._tracking = bool(np.max(np.abs(cmd - self.sim.q_cmd)) > TRACKING_STEP)
        self.sim.apply_command(cmd)  # validated when it arrived

    def _communication_reflex(self):
        """Realtime: stop the arm after ``reflex_periods`` periods without a command while tracking."""
        if self.reflex_periods and self._tracking and self._missed >= self.reflex_periods and not self.sim.fault:
            self.reflex_stops += 1
            self.sim.reflex_stop(
                f"communication_constraints_violation at t = {self.sim.time:.3f} s: {self._missed} "
                f"consecutive control periods without a new command while tracking a trajectory; "
                f"the arm is stopped")

    # ---------------------------------------------------------------- loop
    def _stamp(self):
        if self.mode == "lockstep":
            return ri.stamp_from_seconds(self.sim.time)
        sim_ns = int(round(self.sim.time * 1e9))
        if self._stamp_offset is None:  # the start, or a resync: the stamps meet the wall clock
            self._stamp_offset = self.get_clock().now().nanoseconds - sim_ns
        return ri.stamp_from_nanoseconds(self._stamp_offset + sim_ns)

    def _check_fault(self):
        """A physics fault stopped the arm: said once, in the log and latched on /sim/fault."""
        if self.sim.fault and not self._fault_reported:
            self._fault_reported = True
            self.get_logger().error(f"FAULT: {self.sim.fault}; commands are ignored from now on")
            self.pub_fault.publish(String(data=self.sim.fault))

    def _publish(self):
        self._check_fault()
        sim, k = self.sim, self.steps
        stamp = self._stamp()
        if self.pub_clock is not None:
            self.pub_clock.publish(Clock(clock=stamp))
        js = JointState()
        js.header.stamp = stamp
        js.header.frame_id = self.robot.base_frame
        js.name = self.robot.joint_names
        js.position = sim.q.tolist()
        js.velocity = sim.dq.tolist()
        js.effort = sim.tau_measured.tolist()
        # Contacts and external torques go out before the joint state, so that a controller
        # ticking on the joint state already holds the contacts of the same step.
        if k % self.contacts_every == 0:
            tau = sim.external_torques()
            te = JointState()
            te.header = js.header
            te.name = self.robot.joint_names
            te.effort = tau.tolist()
            self.pub_tau_ext.publish(te)
            ca = ContactArray()
            ca.header = js.header
            for c in sim.contacts():
                m = Contact()
                m.header = js.header
                m.link, m.object, m.source = c.link, c.object, Contact.SOURCE_GROUND_TRUTH
                m.position.x, m.position.y, m.position.z = (float(v) for v in c.position)
                m.normal.x, m.normal.y, m.normal.z = (float(v) for v in c.normal)
                m.force = float(c.force)
                m.stiffness = float(c.stiffness)  # the simulator's truth
                m.stiffness_variance = 0.0
                ca.contacts.append(m)
            self.pub_contacts.publish(ca)
        if k % self.aux_every == 0:
            pos, quat = sim.ee_pose()
            ps = PoseStamped()
            ps.header = js.header
            ps.pose.position.x, ps.pose.position.y, ps.pose.position.z = (float(v) for v in pos)
            (ps.pose.orientation.x, ps.pose.orientation.y, ps.pose.orientation.z,
             ps.pose.orientation.w) = (float(v) for v in quat)
            self.pub_pose.publish(ps)
            w = sim.external_wrench()
            ws = WrenchStamped()
            ws.header = js.header
            ws.wrench.force.x, ws.wrench.force.y, ws.wrench.force.z = (float(v) for v in w[:3])
            ws.wrench.torque.x, ws.wrench.torque.y, ws.wrench.torque.z = (float(v) for v in w[3:])
            self.pub_wrench.publish(ws)
            if sim.scene is not None and sim.scene.bands:
                self.pub_bands.publish(self._bands_msg(js.header))
        self.pub_js.publish(js)
        with self._cmd_lock:
            self._published[ri.nanoseconds_from_stamp(stamp)] = time.perf_counter()
            if len(self._published) > PAIRED_STATES:
                self._published.popitem(last=False)
        if k % self.viewer_every == 0:
            self.pub_js_viewer.publish(js)

    def _bands_msg(self, header):
        bands = self.sim.scene.bands
        msg = BandArray(header=header, names=[b.name for b in bands],
                        rest_length=[float(b.rest_length) for b in bands],
                        max_length=[float(b.max_length) for b in bands])
        msg.length = [self.sim.band_length(b.name) for b in bands]
        msg.tension = [self.sim.band_tension(b.name) for b in bands]
        return msg

    def _done(self):
        return self._stop.is_set() or (self.duration > 0 and self.sim.time >= self.duration - 1e-9)

    def _run(self):
        try:
            self._wall_start = time.perf_counter()
            if self.mode == "lockstep":
                self._run_lockstep()
            else:
                self._run_realtime()
        except Exception as e:  # noqa: BLE001 - report and stop
            if rclpy.ok() and not self._stop.is_set():
                self.get_logger().error(f"simulation loop failed: {e!r}")
        finally:
            self._wall_end = time.perf_counter()
            if self.frames is not None:
                self.frames.close()
            self.finished.set()

    def _run_lockstep(self):
        self._cmd_event.clear()
        self._publish()
        if self.wait_first:
            while not self._got_command and not self._stop.is_set():
                if not self._cmd_event.wait(self.lockstep_timeout):
                    self._publish()  # republish the initial state for late subscribers
        while not self._done():
            t_step = time.perf_counter()
            if not self._cmd_event.wait(self.lockstep_timeout):
                self.lockstep_timeouts += 1
            if self.idle_period > 0 and not self._busy:
                self.paced_steps += 1
                self._stop.wait(max(0.0, t_step + self.idle_period - time.perf_counter()))
            self._cmd_event.clear()
            self._apply_pending()
            self.sim.step()
            self.steps += 1
            self._publish()
            self._write_frame()

    def _write_frame(self):
        if self.frames is not None:
            self.frames.maybe_write(self.sim)
            if self.frames.error:
                self.get_logger().warning(self.frames.error)
                self.frames = None

    def _run_realtime(self):
        dt = self.dt
        next_t = time.perf_counter()
        last_start = None
        self._publish()
        while not self._done():
            next_t += dt
            now = time.perf_counter()
            if next_t - now > SPIN_WINDOW:
                time.sleep(next_t - now - SPIN_WINDOW)
            while time.perf_counter() < next_t:
                time.sleep(0)  # spins without holding the GIL: a command can arrive meanwhile
            start = time.perf_counter()
            if last_start is not None:
                self.step_periods.append(start - last_start)
            last_start = start
            self._apply_pending(count_missed=start <= next_t + dt)
            self._communication_reflex()
            self.sim.step()
            self.steps += 1
            self._publish()
            self._write_frame()
            if time.perf_counter() > next_t + dt:
                self.late_steps += 1
                if time.perf_counter() > next_t + 20 * dt:  # fell far behind: resynchronise
                    now = time.perf_counter()
                    self.resyncs += 1
                    self.unsimulated += now - next_t
                    next_t = now
                    self._stamp_offset = None  # the next stamp is the wall clock's (module docstring)
                    self._missed = 0  # the controller had no states to answer meanwhile

    def stop(self):
        self._stop.set()
        self._cmd_event.set()
        if self._thread.is_alive():
            self._thread.join(timeout=5.0)

    def summary(self) -> dict:
        wall = (getattr(self, "_wall_end", None) or time.perf_counter()) - (self._wall_start or time.perf_counter())
        per = np.asarray(self.step_periods) if self.step_periods else np.zeros(1)
        s = {
            "mode": self.mode,
            "steps": self.steps,
            "sim_time": self.sim.time,
            "wall_time": wall,
            "real_time_factor": self.sim.time / wall if wall > 0 else float("nan"),
            "late_steps": self.late_steps,
            "lockstep_timeouts": self.lockstep_timeouts,
            "paced_steps": self.paced_steps,
            "accepted_commands": self.sim.accepted_commands,
            "rejected_commands": self.sim.rejected_commands,
            "unstable_steps": self.sim.unstable_steps,
            "reflex_stops": self.reflex_stops,
            "substeps": self.sim.substeps,
            "fault": self.sim.fault or "",
        }
        if self.answer_latency:  # each state's own answer (commands that name their state)
            lat = np.asarray(self.answer_latency)
            s.update(command_latency_p50=float(np.percentile(lat, 50)),
                     command_latency_p99=float(np.percentile(lat, 99)),
                     commands_within_1ms=float(np.mean(lat < 1e-3)),
                     states_answered=len(lat) / max(self.steps + 1, 1))
        if self.mode == "realtime" and self.step_periods:
            s.update(period_p50=float(np.percentile(per, 50)), period_p99=float(np.percentile(per, 99)),
                     period_max=float(per.max()),
                     on_time_share=1.0 - self.late_steps / max(self.steps, 1),
                     resyncs=self.resyncs, unsimulated=self.unsimulated)
        return s


def format_summary(s: dict) -> str:
    parts = [f"{s['steps']} steps, {s['sim_time']:.3f} s simulated in {s['wall_time']:.3f} s "
             f"(real-time factor {s['real_time_factor']:.2f}), mode {s['mode']}"]
    if s["mode"] == "realtime" and "period_p50" in s:
        parts.append(f"late steps {s['late_steps']} ({100 * (1 - s['on_time_share']):.2f} %), step period "
                     f"p50 {1e3 * s['period_p50']:.3f} ms p99 {1e3 * s['period_p99']:.3f} ms "
                     f"max {1e3 * s['period_max']:.3f} ms; fell behind real time {s['resyncs']} times, "
                     f"{s['unsimulated']:.3f} s of wall time not simulated")
    else:
        parts.append(f"lockstep timeouts {s['lockstep_timeouts']}, steps paced while idle {s['paced_steps']}")
    if "command_latency_p50" in s:
        parts.append(f"state->command latency (each state's own command) p50 {1e3 * s['command_latency_p50']:.3f} ms "
                     f"p99 {1e3 * s['command_latency_p99']:.3f} ms, answered within 1 ms "
                     f"{100 * s['commands_within_1ms'] * s['states_answered']:.2f} % of states")
    parts.append(f"commands accepted {s['accepted_commands']} rejected {s['rejected_commands']}, "
                 f"physics instabilities {s['unstable_steps']} ({s['substeps']} substeps)")
    if s["mode"] == "realtime":
        parts.append(f"communication reflex stops {s['reflex_stops']}")
    if s["fault"]:
        parts.append(f"FAULT: {s['fault']}")
    return "; ".join(parts)


PAIRED_STATES = 64  # published states kept for pairing with the commands that answer them
SPIN_WINDOW = 5e-5  # s before a step's time: the loop sleeps until then, and spins the rest


def _spin(node):
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    node.start()
    spin_subscriptions([node], executor, until=node.finished.is_set)


def _stop(node):
    node.stop()
    print(f"[franka_sim_bridge] summary: {format_summary(node.summary())}", flush=True)


def main(args=None):
    # a command taken by the main thread waits for the GIL while the physics thread runs Python
    # code: up to the switch interval, 5 ms by default (README, "The simulator node")
    sys.setswitchinterval(2e-4)
    # the simulation loop publishes from its own thread: it is stopped before the context goes down
    return ri.run_node(SimBridgeNode, "franka_sim_bridge", spin=_spin, on_exit=_stop, args=args, own_thread=True)

if __name__ == "__main__":
    sys.exit(main())
