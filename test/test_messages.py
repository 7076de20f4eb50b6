"""contact_aware_msgs: every message and action part imports and round-trips through CDR."""
import math

from rclpy.serialization import deserialize_message, serialize_message


def roundtrip(msg):
    return deserialize_message(serialize_message(msg), type(msg))


def test_contact_array_roundtrip():
    from contact_aware_msgs.msg import Contact, ContactArray

    c = Contact(link="panda_link5", object="band_low", source=Contact.SOURCE_JOINT_TORQUE,
                force=12.5, stiffness=float("inf"), stiffness_variance=float("nan"))
    c.position.x, c.normal.z = 0.5, 1.0
    c.header.frame_id = "panda_link0"
    out = roundtrip(ContactArray(contacts=[c, Contact(link="panda_hand", stiffness=250.0)]))
    assert len(out.contacts) == 2
    a = out.contacts[0]
    assert (a.link, a.object, a.source, a.force, a.position.x, a.normal.z) == (
        "panda_link5", "band_low", Contact.SOURCE_JOINT_TORQUE, 12.5, 0.5, 1.0)
    assert math.isinf(a.stiffness) and math.isnan(a.stiffness_variance)
    assert {Contact.SOURCE_GROUND_TRUTH, Contact.SOURCE_TACTILE, Contact.SOURCE_JOINT_TORQUE} == {0, 1, 2}


def test_controller_status_roundtrip():
    from contact_aware_msgs.msg import ControllerStatus

    s = ControllerStatus(mode=ControllerStatus.MODE_HOLDING, message="stale state",
                         q=[0.1] * 7, q_ref=[0.2] * 7, q_cmd=[0.3] * 7, contact_forces=[1.0, 2.0],
                         predicted_forces=[1.1, 2.1], max_contact_force=2.0, force_limit=10.0,
                         tracking_error=0.01, qp_solve_time=1e-4, tick_compute_time=2e-4,
                         ticks=1000, late_ticks=3, qp_status=-1)
    out = roundtrip(s)
    assert out.mode == ControllerStatus.MODE_HOLDING and out.message == "stale state"
    assert list(out.q_cmd) == [0.3] * 7 and out.ticks == 1000 and out.qp_status == -1
    assert {ControllerStatus.MODE_IDLE, ControllerStatus.MODE_TRACKING,
            ControllerStatus.MODE_HOLDING, ControllerStatus.MODE_FAULT} == {0, 1, 2, 3}


def test_execute_trajectory_action_roundtrip():
    from contact_aware_msgs.action import ExecuteTrajectory
    from trajectory_msgs.msg import JointTrajectoryPoint

    g = ExecuteTrajectory.Goal(force_limit=15.0, goal_tolerance=0.01)
    g.trajectory.joint_names = [f"panda_joint{i}" for i in range(1, 8)]
    g.trajectory.points = [JointTrajectoryPoint(positions=[0.0] * 7)]
    assert roundtrip(g).trajectory.joint_names[6] == "panda_joint7"
    r = ExecuteTrajectory.Result(error_code=ExecuteTrajectory.Result.STUCK, message="stuck",
                                 final_error=0.1, max_contact_force=14.0, duration=3.0)
    assert roundtrip(r).error_code == 2
    assert roundtrip(ExecuteTrajectory.Feedback(progress=0.5)).progress == 0.5
    R = ExecuteTrajectory.Result
    assert (R.SUCCESS, R.INVALID_GOAL, R.STUCK, R.FAULT, R.CANCELED) == (0, 1, 2, 3, 4)


def test_plan_reach_action_roundtrip():
    from contact_aware_msgs.action import PlanReach

    g = PlanReach.Goal(joint_goal=[0.0] * 7, mode=PlanReach.Goal.ABOVE, time_limit=5.0,
                       optimize_goal=True, seed=7)
    g.target_pose.header.frame_id = "panda_link0"
    g.target_pose.pose.position.x = 0.7
    out = roundtrip(g)
    assert out.mode == 1 and out.seed == 7 and out.optimize_goal and out.target_pose.pose.position.x == 0.7
    G = PlanReach.Goal
    assert (G.NO_CONTACT, G.ABOVE, G.BELOW) == (0, 1, 2) and G.ANY not in (0, 1, 2)
    r = PlanReach.Result(error_code=PlanReach.Result.NO_IK, mode=2, max_band_stretch=0.9,
                         path_cost=1.5, planning_time=0.7)
    assert roundtrip(r).error_code == 2
    f = roundtrip(PlanReach.Feedback(stage="bitrrt", iterations=10, tree_size=20, best_cost=1.0, elapsed=0.2))
    assert f.stage == "bitrrt" and f.tree_size == 20
    R = PlanReach.Result
    assert (R.SUCCESS, R.INVALID_GOAL, R.NO_IK, R.NO_PATH, R.TIMEOUT, R.CANCELED) == (0, 1, 2, 3, 4, 5)
