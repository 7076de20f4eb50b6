"""The simulator node over DDS: Franka topics, holding still, lockstep determinism, command
validation and scene errors. Nodes run as child processes (python -m ...)."""
import math
import subprocess
import sys
import time

import numpy as np
import yaml
from geometry_msgs.msg import PoseStamped, WrenchStamped
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from contact_aware_bringup.processes import ros_env
from contact_aware_msgs.msg import ContactArray
from contact_aware_common import ros_interface as ri
from contact_aware_common.config import config_dir, load_robot

SIM = "franka_sim_bridge.sim_bridge_node"
RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
HOME = load_robot("panda").home


def stamp(m):
    return m.header.stamp.sec + m.header.stamp.nanosec * 1e-9


def states_between(fast, slow):
    """Median number of fast-stream states between two consecutive slow-stream messages
    (matched by stamp)."""
    t_fast = np.array([stamp(x) for x in fast])
    t_slow = np.array([stamp(x) for x in slow])
    t_slow = t_slow[(t_slow >= t_fast[0]) & (t_slow <= t_fast[-1])]
    return float(np.median(np.diff(np.searchsorted(t_fast, t_slow))))


def test_publishes_franka_topics_and_holds_still(probe, launch):
    js = probe.record(JointState, ri.JOINT_STATES)
    viewer = probe.record(JointState, ri.JOINT_STATES_MERGED)
    tau = probe.record(JointState, ri.EXTERNAL_TORQUES)
    wrench = probe.record(WrenchStamped, ri.EXTERNAL_WRENCH)
    pose = probe.record(PoseStamped, ri.CURRENT_POSE)
    contacts = probe.record(ContactArray, ri.SIM_CONTACTS)
    sim = launch(SIM, {"mode": "realtime", "scene": "stowing"})
    assert probe.wait_for(lambda: all(len(x) > 2 for x in (js, viewer, tau, wrench, pose, contacts)), 60), sim.output
    t0 = stamp(pose[-1])
    p0 = pose[-1].pose.position
    # two seconds of the robot's own time with no command
    assert probe.wait_for(lambda: stamp(pose[-1]) > t0 + 2.0, 60), sim.output
    p1 = pose[-1].pose.position
    drift = math.dist((p0.x, p0.y, p0.z), (p1.x, p1.y, p1.z))
    assert drift < 1e-3
    m = js[-1]
    assert list(m.name) == [f"panda_joint{i}" for i in range(1, 8)]
    assert len(m.position) == len(m.velocity) == len(m.effort) == 7
    np.testing.assert_allclose(m.position, HOME, atol=1e-3)
    assert len(tau[-1].effort) == 7 and not tau[-1].position
    assert contacts[-1].contacts == []  # home pose is clear of bands and cabinet
    # /joint_states is the 30 Hz viewer copy of the 1 kHz stream: every 33rd state (counted in
    # states, not in wall time, which a loaded machine stretches)
    fast = np.diff([stamp(x) for x in js])
    assert fast.min() < 1.5e-3
    # the stamps advance with the physics (whole control periods from one state to the next),
    # not with the wall clock, which runs ahead of a simulator that falls behind; only a resync
    # (more than 20 periods behind) may break that
    ns = np.diff([x.header.stamp.sec * 1_000_000_000 + x.header.stamp.nanosec for x in js])
    whole = np.mean(ns % 1_000_000 == 0)
    assert whole > 0.95, (whole, ns[:20])
    period = states_between(js, viewer)
    assert 25 <= period <= 45, period
    sim.stop()
    assert "summary:" in sim.output and "real-time factor" in sim.output


def _lockstep_run(probe, launch, name, steps=400):
    """Drive the lockstep simulator with a fixed command sequence indexed by simulation time."""
    dt = 1e-3
    target = HOME + np.array([0.4, 0.3, -0.2, 0.4, 0.3, -0.3, 0.5])
    pub = probe.node.create_publisher(Float64MultiArray, ri.COMMANDS, ri.COMMAND_QOS)
    states = {}

    def on_state(m):
        k = int(round(stamp(m) / dt))
        if k not in states:
            states[k] = (tuple(m.position), tuple(m.velocity))
        a = min(1.0, k / 200.0)
        pub.publish(Float64MultiArray(data=list(HOME + a * (target - HOME))))

    sub = probe.node.create_subscription(JointState, ri.JOINT_STATES, on_state, RELIABLE)
    clock = probe.record(Clock, ri.CLOCK)
    sim = launch(SIM, {"mode": "lockstep", "scene": "stowing", "duration": steps * dt,
                       "lockstep_timeout": 1.0}, name=name)
    assert sim.wait(120) == 0, sim.output
    probe.call(probe.node.destroy_subscription, sub)  # in the spin thread (see spinner.py)
    probe.call(probe.node.destroy_publisher, pub)  # in the spin thread (see spinner.py)
    assert clock, "lockstep publishes /clock"
    assert "lockstep timeouts 0" in sim.output, sim.output
    return states


def test_lockstep_is_bit_identical_across_runs(probe, launch):
    a = _lockstep_run(probe, launch, "run_a")
    time.sleep(0.5)
    b = _lockstep_run(probe, launch, "run_b")
    ks = sorted(set(a) & set(b))
    assert len(ks) >= 395 and ks[-1] >= 399
    for k in ks:
        assert a[k] == b[k], f"state {k} differs"
    # and the arm really moved under the command
    assert abs(a[ks[-1]][0][0] - HOME[0]) > 0.1


def test_malformed_commands_are_rejected_and_last_valid_kept(probe, launch):
    js = probe.record(JointState, ri.JOINT_STATES)
    pub = probe.node.create_publisher(Float64MultiArray, ri.COMMANDS, ri.COMMAND_QOS)
    # commands at 20 Hz, not a 1 kHz control loop: the communication reflex is off here
    sim = launch(SIM, {"mode": "realtime", "scene": "stowing", "communication_reflex_periods": 0})
    assert probe.wait_for(lambda: len(js) > 5 and pub.get_subscription_count() > 0, 60), sim.output
    good = HOME + np.array([0.1, 0.05, 0.0, 0.1, 0.0, 0.0, 0.1])
    for _ in range(3):
        pub.publish(Float64MultiArray(data=list(good)))
        time.sleep(0.05)
    bad = [[0.0] * 6, [math.nan] * 7, list(good[:6]) + [9.0]]
    for b in bad:
        pub.publish(Float64MultiArray(data=b))
        time.sleep(0.05)
    t_end = stamp(js[-1]) + 3.0  # 10 time constants of the wrist's impedance (Dq / Kq = 0.3 s)
    assert probe.wait_for(lambda: stamp(js[-1]) > t_end, 60)
    np.testing.assert_allclose(js[-1].position, good, atol=2e-3)
    assert all(math.isfinite(v) for v in js[-1].position)
    sim.stop()
    out = sim.output
    assert "rejected command" in out and "rejected 3" in out, out
    assert "has 6 values, expected 7" in out


def test_broken_scene_file_names_the_field(tmp_path):
    data = yaml.safe_load((config_dir() / "scenes" / "stowing.yaml").read_text())
    data["scene"]["bands"][1]["stiffness"] = -100.0
    bad = tmp_path / "bad_scene.yaml"
    bad.write_text(yaml.safe_dump(data))
    r = subprocess.run([sys.executable, "-m", SIM, "--ros-args", "-p", f"scene:={bad}"],
                       capture_output=True, text=True, env=ros_env(), timeout=60)
    assert r.returncode == 2
    assert "scene.bands[1].stiffness" in r.stderr and "must be > 0" in r.stderr


def test_physics_instability_is_a_latched_fault_and_the_arm_stops(probe, launch, tmp_path):
    """A 5000 N/m band with one physics step per millisecond blows up: the node publishes the
    fault once on /sim/fault (naming the band body), stops the arm and never publishes a NaN."""
    from std_msgs.msg import String

    doc = yaml.safe_load((config_dir() / "scenes" / "stowing.yaml").read_text())
    for b in doc["scene"]["bands"]:
        b["stiffness"] = 5000.0
    path = tmp_path / "stiff.yaml"
    path.write_text(yaml.safe_dump(doc))
    faults = probe.record(String, ri.SIM_FAULT, ri.FAULT_QOS)
    js = probe.record(JointState, ri.JOINT_STATES, RELIABLE)
    sim = launch(SIM, {"mode": "lockstep", "scene": str(path), "substeps": 1, "lockstep_timeout": 0.02,
                       "lockstep_wait_first_command": False})
    assert probe.wait_for(lambda: len(faults) > 0, 60), sim.output
    assert "band" in faults[0].data and "physics instability" in faults[0].data
    n = len(js)
    assert probe.wait_for(lambda: len(js) > n + 20, 60), sim.output
    later = js[n:]
    assert all(np.all(np.isfinite(m.position)) and np.all(np.isfinite(m.velocity)) for m in js)
    assert all(np.abs(m.velocity).max() == 0.0 for m in later)  # stopped
    np.testing.assert_allclose(later[-1].position, later[0].position, atol=0)
    sim.stop()
    assert len(faults) == 1
    assert "FAULT" in sim.output


def test_communication_reflex_stops_a_tracked_arm_whose_commands_stop(probe, launch):
    """Realtime: a constant (holding) command at 20 Hz is no fault; commands that move the
    target and then stop make the simulator stop the arm after 20 periods, as a Franka does with
    communication_constraints_violation, and say so once on /sim/fault."""
    from std_msgs.msg import String

    faults = probe.record(String, ri.SIM_FAULT, ri.FAULT_QOS)
    js = probe.record(JointState, ri.JOINT_STATES, RELIABLE)
    pub = probe.node.create_publisher(Float64MultiArray, ri.COMMANDS, ri.COMMAND_QOS)
    sim = launch(SIM, {"mode": "realtime", "scene": "stowing"})
    assert probe.wait_for(lambda: len(js) > 5 and pub.get_subscription_count() > 0, 60), sim.output
    for _ in range(10):  # holding: the same target as the simulator's own
        pub.publish(Float64MultiArray(data=list(HOME)))
        time.sleep(0.05)
    assert not faults, faults[0].data
    for a in (0.01, 0.02):  # two commands that move the target, then none
        pub.publish(Float64MultiArray(data=list(HOME + a)))
    assert probe.wait_for(lambda: len(faults) > 0, 30), sim.output
    assert "communication_constraints_violation" in faults[0].data, faults[0].data
    n = len(js)
    assert probe.wait_for(lambda: len(js) > n + 50, 30), sim.output
    later = js[n:]
    assert all(np.abs(m.velocity).max() == 0.0 for m in later)  # stopped
    np.testing.assert_allclose(later[-1].position, later[0].position, atol=0)
    pub.publish(Float64MultiArray(data=list(HOME)))  # ignored after the fault
    time.sleep(0.2)
    np.testing.assert_allclose(js[-1].position, later[0].position, atol=0)
    sim.stop()
    assert len(faults) == 1
    assert "communication reflex stops 1" in sim.output, sim.output[-1500:]


def test_lockstep_paces_its_steps_only_while_no_trajectory_goal_is_active(probe, launch):
    """lockstep_idle_period: while the idle action has no accepted or executing goal, a step
    takes at least the period of wall time; with one executing, the simulator steps as fast as
    its commands come; when the goal ends, it paces again."""
    from action_msgs.msg import GoalStatus, GoalStatusArray
    from rclpy.qos import qos_profile_action_status_default

    period, action = 0.02, "/pacing_test/execute"
    status_pub = probe.node.create_publisher(GoalStatusArray, action + "/_action/status",
                                             qos_profile_action_status_default)
    pub = probe.node.create_publisher(Float64MultiArray, ri.COMMANDS, ri.COMMAND_QOS)
    stamps = []

    def on_state(m):  # an echo controller: a command for every state
        stamps.append((time.perf_counter(), stamp(m)))
        pub.publish(Float64MultiArray(data=list(HOME)))

    probe.node.create_subscription(JointState, ri.JOINT_STATES, on_state, RELIABLE)
    sim = launch(SIM, {"mode": "lockstep", "scene": "stowing", "lockstep_idle_period": period,
                       "idle_action": action, "lockstep_timeout": 1.0})

    def steps_per_second(seconds):
        n0, t0 = len(stamps), time.perf_counter()
        time.sleep(seconds)
        return (len(stamps) - n0) / (time.perf_counter() - t0)

    def set_status(status):
        s = GoalStatus(status=status)
        status_pub.publish(GoalStatusArray(status_list=[s]))

    assert probe.wait_for(lambda: len(stamps) > 10, 60), sim.output
    idle = steps_per_second(2.0)
    assert 0 < idle <= 1.1 / period, idle
    set_status(GoalStatus.STATUS_EXECUTING)
    assert probe.wait_for(lambda: steps_per_second(0.5) > 3 / period, 20), sim.output
    set_status(GoalStatus.STATUS_SUCCEEDED)
    time.sleep(0.2)
    idle_again = steps_per_second(2.0)
    assert idle_again <= 1.1 / period, idle_again
    # the simulated time is continuous: one step of 1 ms per state, paced or not
    sim_t = np.array([s for _, s in stamps])
    np.testing.assert_allclose(np.diff(sim_t)[np.diff(sim_t) > 0], 1e-3, atol=1e-9)
    sim.stop()
    assert "steps paced while idle" in sim.output and "steps paced while idle 0" not in sim.output, sim.output[-1500:]
