"""The planner node over DDS: PlanReach against the simulator's joint states."""
import math

import numpy as np
from visualization_msgs.msg import MarkerArray

from contact_aware_bringup.demo import plan_goal
from contact_aware_msgs.action import PlanReach
from contact_aware_common import ros_interface as ri
from contact_aware_common.config import load_robot, load_scene

from test.control_helpers import wait_ready

R = load_robot("panda")
SCENE = load_scene("stowing")
RES = PlanReach.Result


def plan(probe, goal, feedback=None, timeout=120):
    action = probe.action(PlanReach, ri.PLAN_REACH)
    assert action.wait_for_server(60)
    handle = action.send(goal, (lambda f: feedback.append(f.feedback)) if feedback is not None else None)
    return action.checked(handle, timeout)


def pose_goal(mode=PlanReach.Goal.BELOW, frame="panda_link0"):
    g = plan_goal(SCENE, mode, seed=1, time_limit=60.0)  # the demo's goal
    g.target_pose.header.frame_id = frame
    return g


def test_plan_reach_over_dds(probe, launch):
    sim = launch("franka_sim_bridge.sim_bridge_node", {"mode": "realtime"}, name="sim")
    planner = launch("contact_aware_planning.planner_node", {}, name="planner")
    markers = probe.record(MarkerArray, ri.PLANNER_MARKERS)
    wait_ready(probe, [sim])
    feedback = []
    res = plan(probe, pose_goal(), feedback)
    assert res.error_code == RES.SUCCESS, res.message + planner.output[-2000:]
    assert res.mode == PlanReach.Goal.BELOW and 0 < res.max_band_stretch <= 1.0
    traj = res.trajectory
    assert list(traj.joint_names) == R.joint_names and len(traj.points) >= 2
    q0 = np.array(traj.points[0].positions)
    assert np.abs(q0 - R.home).max() < 1e-2  # starts where the simulated robot is
    times = [p.time_from_start.sec + 1e-9 * p.time_from_start.nanosec for p in traj.points]
    assert all(b > a for a, b in zip(times, times[1:]))
    for a, b, ta, tb in zip(traj.points, traj.points[1:], times, times[1:]):
        v = np.abs(np.subtract(b.positions, a.positions)) / (tb - ta)
        assert np.all(v <= R.dq_max + 1e-9)
    assert feedback and any(f.stage.startswith("bitrrt") or f.stage == "goal" for f in feedback)
    assert probe.wait_for(lambda: len(markers) > 0, 10)
    ns = {m.ns for m in markers[-1].markers}
    assert {"ee_path", "bands_at_goal"} <= ns

    bad = pose_goal(frame="camera_link")
    r = plan(probe, bad)
    assert r.error_code == RES.INVALID_GOAL and "unknown frame" in r.message
    g = PlanReach.Goal(joint_goal=[0.0] * 6, mode=PlanReach.Goal.ANY)
    r = plan(probe, g)
    assert r.error_code == RES.INVALID_GOAL and "6 values" in r.message
    g = pose_goal()
    g.target_pose.pose.position.x = math.nan
    r = plan(probe, g)
    assert r.error_code == RES.INVALID_GOAL and "NaN" in r.message
    g = pose_goal()
    g.target_pose.pose.position.x = 2.5
    r = plan(probe, g)
    assert r.error_code == RES.NO_IK
