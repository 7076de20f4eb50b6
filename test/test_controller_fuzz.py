"""Fuzz of the running controller over DDS (lockstep simulator): malformed contact estimates and
malformed goals while it tracks a trajectory. The command stream stays finite, inside the joint
limits and the step bound, no state goes unanswered (a lockstep timeout of the simulator: in
lockstep the simulator waits for each command, so no timeout means no tick skipped and no gap
in the command stream in simulated time), and no bad goal ends in SUCCESS."""
import math
import re
import threading
import time

import numpy as np
from geometry_msgs.msg import Point, Vector3
from std_msgs.msg import Float64MultiArray

from contact_aware_msgs.action import ExecuteTrajectory
from contact_aware_msgs.msg import Contact, ContactArray, ControllerStatus
from contact_aware_common import ros_interface as ri
from contact_aware_common.config import load_robot
from test.control_helpers import RELIABLE, trajectory_msg, wait_ready

R = load_robot("panda")
RES = ExecuteTrajectory.Result
FUZZ_TOPIC = "/fuzz/contacts"
# s of wall time: the simulator steps without a command after this; counted. 0.8 s as in
# test_a_goal_of_100000_points_does_not_stall_the_tick: 0.5 s was hit once in 5740 states of a
# clean-clone run on a slow machine (state->command p99 9.2 ms, 1.7 % of states within 1 ms;
# the cause, scheduling or a pause in a node, was not found), and passed in the runs before
LOCKSTEP_TIMEOUT = 0.8


def _contact(link="panda_link5", p=(0.3, 0.0, 0.5), n=(0.0, 0.0, 1.0), f=1.0, k=float("inf"), var=0.0,
             obj="cabinet/left_wall"):
    return Contact(link=link, object=obj, position=Point(x=float(p[0]), y=float(p[1]), z=float(p[2])),
                   normal=Vector3(x=float(n[0]), y=float(n[1]), z=float(n[2])), force=float(f),
                   stiffness=float(k), stiffness_variance=float(var))


def _many(count, rng):
    links = R.link_names
    normals = rng.normal(size=(count, 3))
    normals /= np.linalg.norm(normals, axis=1)[:, None]
    return [_contact(links[i % len(links)], rng.uniform(-0.5, 0.5, 3) + [0.3, 0.0, 0.5],
                     normals[i], rng.uniform(0, 5), obj=f"thing{i}") for i in range(count)]


NAN = float("nan")
CONTACT_CASES = {
    "huge force": lambda rng: [_contact(f=1e9)],
    "200 contacts": lambda rng: _many(200, rng),
    "nan position": lambda rng: [_contact(p=(NAN, 0.0, 0.5))],
    "nan normal": lambda rng: [_contact(n=(NAN, 0.0, 1.0))],
    "zero normal": lambda rng: [_contact(n=(0.0, 0.0, 0.0))],
    "unknown link": lambda rng: [_contact(link="elbow")],
    "far away": lambda rng: [_contact(p=(50.0, 0.0, 0.0))],
    "negative force": lambda rng: [_contact(f=-20.0)],
    "bad stiffness": lambda rng: [_contact(f=3.0, k=-5.0, var=-1.0, obj="band_low"),
                                  _contact(f=3.0, k=NAN, var=NAN, obj="band_high")],
    "opposing": lambda rng: [_contact(n=(0, 0, 1), f=5.0), _contact(n=(0, 0, -1), f=5.0, obj="cabinet/floor")],
    "nan force": lambda rng: [_contact(f=NAN)],
    "finger": lambda rng: [_contact(link="panda_leftfinger", f=1.0)],  # a body of the robot: admitted
}


class Relay:
    """Republishes the simulator's ground-truth contacts (same stamps) to the controller, with the
    current fuzz case's contacts added."""

    def __init__(self, probe):
        self.case = None
        self.made = {}
        self.rng = np.random.default_rng(0)
        self.sent = 0
        self.pub = probe.node.create_publisher(ContactArray, FUZZ_TOPIC, ri.STATE_PUB_QOS)
        probe.node.create_subscription(ContactArray, ri.SIM_CONTACTS, self._on, ri.STATE_SUB_QOS)

    def _on(self, msg):
        case = self.case
        if case is not None:
            if case not in self.made:
                self.made[case] = CONTACT_CASES[case](self.rng)
            msg.contacts = list(msg.contacts) + self.made[case]
        self.pub.publish(msg)
        self.sent += 1


def _send(probe, traj, timeout=120.0):
    action = probe.action(ExecuteTrajectory, ri.EXECUTE_TRAJECTORY)
    assert action.wait_for_server(60)
    handle = action.send(ExecuteTrajectory.Goal(trajectory=traj), None)
    if not handle.accepted:
        return None
    return action.checked(handle, timeout)


HANDLED = [c for c in CONTACT_CASES if c not in ("huge force", "200 contacts")]


def test_fuzzed_inputs_never_stall_or_break_the_command_stream(probe, launch):
    _fuzz(probe, launch, HANDLED)


def test_fuzzed_heavy_contacts_never_stall_the_command_stream(probe, launch):
    """A phantom contact far above the bound (clamped to 200 N) and 200 contacts (merged per
    link): once an xfail, when the first cost 20-1000 ms a tick (a wound-up model bias)
    and the second 8-30 ms (solver iterations, a scalar admission)."""
    _fuzz(probe, launch, ["huge force", "200 contacts"], goals=False)


def _fuzz(probe, launch, cases, goals=True):
    sim = launch("franka_sim_bridge.sim_bridge_node",
                 {"scene": "stowing", "mode": "lockstep", "lockstep_timeout": LOCKSTEP_TIMEOUT}, name="sim")
    ctl = launch("contact_aware_control.controller_node", {"force_limit": 10.0, "use_sim_time": True},
                 name="controller", args=["--ros-args", "-r", f"/contacts/estimated:={FUZZ_TOPIC}"])
    relay = Relay(probe)
    cmds = probe.record(Float64MultiArray, ri.COMMANDS, RELIABLE)
    status = probe.record(ControllerStatus, ri.CONTROLLER_STATUS, RELIABLE)
    wait_ready(probe, [sim, ctl])

    # a slow free-space trajectory to track while the inputs are fuzzed
    far = R.home + np.array([0.4, 0.0, 0.0, 0.2, 0.0, 0.0, 0.0])
    results = {}
    tracked = threading.Thread(target=lambda: results.setdefault(
        "tracked", _send(probe, trajectory_msg(R.joint_names, [0.0, 60.0], [R.home, far]), 300.0)))
    tracked.start()
    assert probe.wait_for(lambda: status and status[-1].mode == ControllerStatus.MODE_TRACKING, 30)
    messages = {}
    for case in cases:
        n0 = len(status)
        relay.case = case
        assert probe.wait_for(lambda: len(status) >= n0 + 20, 60), case  # 200 ticks of the case
        messages[case] = {s.message for s in list(status)[n0 + 2:]}
        relay.case = None
        assert probe.wait_for(lambda: len(status) >= n0 + 30, 60)
    # every rejected or clamped input says so in the status
    for case in {"nan position", "nan normal", "zero normal", "unknown link", "far away", "nan force"} & set(cases):
        assert any("rejected" in m for m in messages[case]), (case, messages[case])
    for case in {"huge force", "negative force", "bad stiffness"} & set(cases):
        assert any("clamped" in m or "rigid" in m for m in messages[case]), (case, messages[case])
    if "finger" in cases:
        assert not any("rejected" in m for m in messages["finger"]), messages["finger"]
    if "200 contacts" in cases:
        assert any("merged" in m for m in messages["200 contacts"]), messages["200 contacts"]
    if goals:
        _bad_goals(probe, status, far)
    else:  # a short goal where the arm is preempts the tracked one
        q_now = list(status[-1].q)
        res = _send(probe, trajectory_msg(R.joint_names, [0.0, 0.5], [q_now, q_now]), 120.0)
        assert res is not None and res.error_code != RES.INVALID_GOAL, res and res.message
    tracked.join(60)
    assert results["tracked"] is not None and results["tracked"].error_code != RES.SUCCESS
    _check_stream(cmds, sim, ctl, min_commands=250 * len(cases))


def _bad_goals(probe, status, far):
    # malformed goals while the trajectory runs: each gets a result, none SUCCESS
    q = R.home
    fast = q.copy()
    fast[3] += 2.0
    bad_goals = {
        "2 rad in 10 ms": trajectory_msg(R.joint_names, [0.0, 0.01], [q, fast]),
        "nan": trajectory_msg(R.joint_names, [0.0, 1.0], [q, [NAN] * 7]),
        "wrong names": trajectory_msg(["a"] * 7, [0.0, 1.0], [q, q]),
        "wrong count": trajectory_msg(R.joint_names[:6], [0.0, 1.0], [q[:6], q[:6]]),
        "outside limits": trajectory_msg(R.joint_names, [0.0, 5.0], [q, R.q_max + 0.5]),
        "empty": trajectory_msg(R.joint_names, [], []),
    }
    for name, traj in bad_goals.items():
        res = _send(probe, traj)
        assert res is None or res.error_code != RES.SUCCESS, (name, res.message)
        assert res is None or res.error_code == RES.INVALID_GOAL, (name, res.error_code, res.message)
    assert "velocity limit" in _send(probe, bad_goals["2 rad in 10 ms"]).message

    # a goal of 10 000 points (2 s), valid: received and prepared off the tick; it preempts the
    # running trajectory
    n = 10000
    times = np.arange(n) * 2e-4
    q_now = np.array(status[-1].q)
    pts = [list(q_now + (far - q_now) * 0.01 * k / n) for k in range(n)]
    res_big = _send(probe, trajectory_msg(R.joint_names, times, pts), 120.0)
    assert res_big is not None and res_big.error_code != RES.INVALID_GOAL, res_big.message


def _check_stream(cmds, sim, ctl, min_commands):
    # the command stream: finite, inside the limits and the step bound, no state unanswered
    Q = np.array([c.data for c in list(cmds)])
    assert len(Q) > min_commands and np.all(np.isfinite(Q))
    assert np.all(Q >= R.q_min - 1e-9) and np.all(Q <= R.q_max + 1e-9)
    assert np.all(np.abs(np.diff(Q, axis=0)) <= R.dq_max * 1e-3 + 1e-9)
    sim.stop(timeout=30.0)  # its summary is printed on a clean exit; a loaded machine is slow
    m = re.search(r"lockstep timeouts (\d+)", sim.output)
    assert m, sim.output[-2000:]
    assert int(m.group(1)) == 0, f"{m.group(1)} states waited more than {LOCKSTEP_TIMEOUT} s for a command"
    ctl.stop()
    assert "contact estimate rejected" in ctl.output or "contact estimate adjusted" in ctl.output


def test_a_goal_of_100000_points_does_not_stall_the_tick(probe, launch):
    """The goal is converted in the goal receiver's process: in lockstep with a 0.8 s timeout, no
    state waits that long for its command while a 100 000-point goal arrives. Converted on the
    tick's path, this goal stalled the stream for 1.5 s (rclpy takes 1.0-2.7 s to convert it on
    this 2-core machine). Shorter timeouts catch scheduling instead: 0.1 s was hit once in
    11 798 states with other jobs running, and 0.3 s once in 12 018 states in a clean-clone run
    (state->command p99 4 ms in that run)."""
    sim = launch("franka_sim_bridge.sim_bridge_node",
                 {"scene": "stowing", "mode": "lockstep", "lockstep_timeout": 0.8}, name="sim")
    ctl = launch("contact_aware_control.controller_node", {"use_sim_time": True}, name="controller",
                 args=["--ros-args", "-r", "/contacts/estimated:=/sim/contacts"])
    status = probe.record(ControllerStatus, ri.CONTROLLER_STATUS, RELIABLE)
    wait_ready(probe, [sim, ctl])
    assert probe.wait_for(lambda: len(status) > 5, 30)
    n = 100000
    q_now = np.array(status[-1].q)
    far = q_now + np.array([0.2, 0.0, 0.0, 0.1, 0.0, 0.0, 0.0])
    times = np.arange(n) * 1e-4  # 10 s
    pts = q_now + np.outer(np.arange(n) / (n - 1), far - q_now)
    res = _send(probe, trajectory_msg(R.joint_names, times, pts), 300.0)
    assert res is not None and res.error_code == RES.SUCCESS, res and res.message
    sim.stop(timeout=30.0)  # its summary is printed on a clean exit; a loaded machine is slow
    m = re.search(r"lockstep timeouts (\d+)", sim.output)
    assert m and int(m.group(1)) == 0, sim.output[-1500:]
