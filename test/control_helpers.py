"""Helpers for closed-loop tests: send an ExecuteTrajectory goal and record ground truth."""
from __future__ import annotations

import time

from builtin_interfaces.msg import Duration
from rclpy.qos import QoSProfile, ReliabilityPolicy
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from contact_aware_msgs.action import ExecuteTrajectory
from contact_aware_msgs.msg import ContactArray, ControllerStatus
from contact_aware_common import ros_interface as ri

RELIABLE = QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE)


def trajectory_msg(names, times, points):
    jt = JointTrajectory(joint_names=list(names))
    for t, p in zip(times, points):
        sec = int(t)
        jt.points.append(JointTrajectoryPoint(positions=[float(v) for v in p],
                                              time_from_start=Duration(sec=sec, nanosec=int((t - sec) * 1e9))))
    return jt


def execute(probe, traj_msg, *, force_limit=0.0, goal_tolerance=0.0, timeout=300.0, feedback=None,
            cancel_after=None):
    action = probe.action(ExecuteTrajectory, ri.EXECUTE_TRAJECTORY)
    assert action.wait_for_server(60), "controller action server not available"
    goal = ExecuteTrajectory.Goal(trajectory=traj_msg, force_limit=float(force_limit),
                                  goal_tolerance=float(goal_tolerance))
    handle = action.send(goal, (lambda f: feedback.append(f.feedback)) if feedback is not None else None)
    assert handle.accepted
    if cancel_after is not None:
        time.sleep(cancel_after)
        assert action.cancel(handle), "cancel not answered"
    return action.checked(handle, timeout)


def record_ground_truth(probe):
    contacts = probe.record(ContactArray, ri.SIM_CONTACTS, RELIABLE)
    status = probe.record(ControllerStatus, ri.CONTROLLER_STATUS, RELIABLE)
    return contacts, status


def peak_force(contact_msgs, objects=None) -> float:
    peak = 0.0
    for m in list(contact_msgs):
        for c in m.contacts:
            if objects is None or any(c.object.startswith(o) for o in objects):
                peak = max(peak, c.force)
    return peak


def wait_ready(probe, procs, timeout=60):
    """Until the robot publishes and (if running) the controller has ticked on its states."""
    from sensor_msgs.msg import JointState

    js = probe.record(JointState, ri.JOINT_STATES)
    status = probe.record(ControllerStatus, ri.CONTROLLER_STATUS)
    has_controller = any(p.name == "controller" for p in procs)
    ok = probe.wait_for(lambda: len(js) > 0 and (len(status) > 0 or not has_controller), timeout)
    assert ok, "\n".join(p.output[-2000:] for p in procs)
    return js
