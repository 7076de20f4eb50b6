"""Controller and estimator nodes against the lockstep simulator over DDS."""
import math
import time

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from sensor_msgs.msg import JointState

from contact_aware_bringup.control_stack import start_stack, stop_stack
from contact_aware_msgs.action import ExecuteTrajectory
from contact_aware_msgs.msg import ContactArray, ControllerStatus
from contact_aware_common import ros_interface as ri
from contact_aware_common.config import load_robot
from std_msgs.msg import Float64MultiArray

from test.control_helpers import (RELIABLE, execute, peak_force, record_ground_truth, trajectory_msg,
                                  wait_ready)

from pathlib import Path

R = load_robot("panda")
SCENES = Path(__file__).parent / "scenes"
RES = ExecuteTrajectory.Result


@pytest.fixture
def stack(tmp_path):
    procs = []

    def _start(*args, **kw):
        procs.extend(start_stack(*args, log_dir=tmp_path, **kw))
        return procs

    yield _start
    stop_stack(procs)


def sweep(q1):
    b = R.home.copy()
    b[0] = q1
    return b


@pytest.mark.parametrize("container", [False, True], ids=["two_processes", "control_container"])
def test_soft_contact_bounded_over_dds(probe, stack, container):
    """With the estimator and the controller in two processes, and in one (control_container):
    the band's force held at the limit, the estimator's stiffness on /contacts/estimated."""
    f_max = 8.0
    procs = stack(str(SCENES / "band_push.yaml"), mode="lockstep", law="qp", force_limit=f_max,
                  container=container)
    if container:
        assert [p.name for p in procs] == ["controller", "sim"]
    contacts, status = record_ground_truth(probe)
    estimated = probe.record(ContactArray, ri.CONTACTS_ESTIMATED, RELIABLE)
    wait_ready(probe, procs)
    feedback = []
    res = execute(probe, trajectory_msg(R.joint_names, [0.0, 2.0], [R.home, sweep(1.0)]), feedback=feedback)
    # the band holds the arm back at the force limit: the controller reports STUCK
    assert res.error_code == RES.STUCK, res.message
    peak = peak_force(contacts, ["band"])
    assert 0.8 * f_max < peak < 1.1 * f_max
    assert res.max_contact_force < 1.1 * f_max
    assert feedback and 0.0 <= feedback[-1].progress <= 1.0
    assert status and status[-1].force_limit == f_max
    ks = [c.stiffness for m in estimated[-200:] for c in m.contacts]
    assert ks and all(k > 0 for k in ks) and any(math.isfinite(k) for k in ks)


def test_plain_baseline_exceeds_the_limit_over_dds(probe, stack):
    f_max = 8.0
    procs = stack(str(SCENES / "band_push.yaml"), mode="lockstep", law="plain", force_limit=f_max)
    contacts, _ = record_ground_truth(probe)
    wait_ready(probe, procs)
    res = execute(probe, trajectory_msg(R.joint_names, [0.0, 2.0], [R.home, sweep(1.0)]), goal_tolerance=0.05)
    assert peak_force(contacts, ["band"]) > 3 * f_max
    # the arm got there, but over a broken limit: never a SUCCESS
    assert res.error_code in (RES.FORCE_LIMIT_EXCEEDED, RES.STUCK), (res.error_code, res.message)
    assert res.limit_violated and res.max_contact_force > 1.1 * f_max
    if res.error_code == RES.FORCE_LIMIT_EXCEEDED:
        assert "above" in res.message and res.final_error < 0.05


def test_free_space_tracking_and_bad_goals(probe, stack):
    procs = stack("stowing", mode="lockstep", law="qp", force_limit=10.0)
    _, status = record_ground_truth(probe)
    js = wait_ready(probe, procs)
    goal = R.home + np.array([0.2, 0.1, -0.1, 0.15, 0.1, -0.1, 0.2])
    res = execute(probe, trajectory_msg(R.joint_names, [0.0, 1.0], [R.home, goal]), goal_tolerance=1e-3)
    assert res.error_code == RES.SUCCESS, res.message
    assert res.final_error < 1e-3 and res.max_contact_force == 0.0
    home = list(R.home)
    bad = [
        (trajectory_msg(R.joint_names[:6], [1.0], [home[:6]]), "joint names"),
        (trajectory_msg(R.joint_names[:6] + ["wrist"], [1.0], [home]), "unknown joint"),
        (trajectory_msg(R.joint_names, [1.0], [[math.nan] * 7]), "NaN"),
        (trajectory_msg(R.joint_names, [1.0, 1.0], [home, home]), "strictly increasing"),
        (trajectory_msg(R.joint_names, [1.0], [home[:3] + [0.3] + home[4:]]), "outside"),
    ]
    q_before = np.array(js[-1].position)
    for traj, msg in bad:
        r = execute(probe, traj)
        assert r.error_code == RES.INVALID_GOAL and msg in r.message, r.message
    time.sleep(0.3)
    # nothing moved for a bad goal
    assert np.abs(np.array(js[-1].position) - q_before).max() < 1e-3


def test_cancel_stops_tracking(probe, stack):
    procs = stack("stowing", mode="lockstep", law="qp", force_limit=10.0)
    wait_ready(probe, procs)
    far = R.home + np.array([0.6, 0.0, 0.0, 0.3, 0.0, 0.0, 0.0])
    res = execute(probe, trajectory_msg(R.joint_names, [0.0, 30.0], [R.home, far]), cancel_after=1.0)
    assert res.error_code == RES.CANCELED


def test_stale_state_makes_the_controller_hold(probe, launch):
    """No simulator: the probe plays the robot. Fresh states, then states stamped 1 s in the past."""
    ctl = launch("contact_aware_control.controller_node", {"force_limit": 10.0}, name="controller",
                 args=["--ros-args", "-r", "/contacts/estimated:=/sim/contacts"])
    cmds = probe.record(Float64MultiArray, ri.COMMANDS, RELIABLE)
    status = probe.record(ControllerStatus, ri.CONTROLLER_STATUS, RELIABLE)
    pub_js = probe.node.create_publisher(JointState, ri.JOINT_STATES, ri.STATE_PUB_QOS)
    pub_c = probe.node.create_publisher(ContactArray, ri.SIM_CONTACTS, ri.STATE_PUB_QOS)
    clock = probe.node.get_clock()

    def send(age):
        now = clock.now().nanoseconds * 1e-9
        t = now - age
        stamp = Time(sec=int(t), nanosec=int((t % 1) * 1e9))
        ca = ContactArray()
        ca.header.stamp = stamp
        pub_c.publish(ca)
        time.sleep(0.002)
        m = JointState(name=R.joint_names, position=list(R.home), velocity=[0.0] * 7, effort=[0.0] * 7)
        m.header.stamp = stamp
        pub_js.publish(m)

    assert probe.wait_for(lambda: pub_js.get_subscription_count() > 0, 30), ctl.output
    # fresh states until the controller answers them (its subscription is matched before the
    # node spins: on a cold start, a fixed burst of states could all come before its first tick)
    deadline = time.monotonic() + 30
    while len(cmds) <= 20 and time.monotonic() < deadline:
        send(0.0)
        time.sleep(0.003)
    assert len(cmds) > 20, ctl.output
    assert probe.wait_for(lambda: len(status) > 0, 30), ctl.output
    assert status[-1].mode in (ControllerStatus.MODE_IDLE, ControllerStatus.MODE_TRACKING)
    # a goal that would move the arm, then the state goes stale
    action = probe.action(ExecuteTrajectory, ri.EXECUTE_TRAJECTORY)
    assert action.wait_for_server(30)
    goal = ExecuteTrajectory.Goal(trajectory=trajectory_msg(R.joint_names, [0.0, 5.0], [R.home, R.home + 0.3]))
    assert action.send(goal).accepted
    time.sleep(0.5)
    n0 = len(cmds)
    for _ in range(150):
        send(1.0)
        time.sleep(0.003)
    assert probe.wait_for(lambda: len(cmds) > n0 + 50, 30)
    held = [list(c.data) for c in cmds[n0 + 5:]]
    assert all(h == held[0] for h in held), "the command moved while the state was stale"
    assert all(math.isfinite(v) for v in held[0])
    assert any(s.mode == ControllerStatus.MODE_HOLDING and "stale joint state" in s.message for s in status[-10:])
