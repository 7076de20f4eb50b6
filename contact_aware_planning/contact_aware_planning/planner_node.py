"""contact_aware_planner: serves /contact_aware_planner/plan_reach (PlanReach).

Plans from the current /franka/joint_states (read when the goal arrives) to an end-effector pose (in the robot base frame) or
a joint goal, in a mode (ANY, NO_CONTACT, ABOVE, BELOW), within a time limit, for a seed;
publishes feedback while planning, honours cancel, and answers with a time-parameterised
trajectory or a clear error code. /contact_aware_planner/markers shows the band model along the
planned path and the end-effector path; /contact_aware_planner/planned_trajectory (latched)
repeats the last successful plan's trajectory for recorders and viewers.

The planner keeps no clock of its own: the trajectory is stamped with the start state's stamp
(the joint state it plans from), which is the simulator's time in lockstep and the robot's in
realtime. So it needs no ``use_sim_time`` and the launchers start it without: with it, rclpy's
time source subscribes to /clock, which the lockstep simulator publishes at every step (up to
1 kHz), and the multi-threaded executor woke for each message and rebuilt its wait set, taking a
fifth to a third of a core from the planning thread while it planned (README "Benchmarks").
"""
from __future__ import annotations

import sys
import threading
import time
from pathlib import Path

from contact_aware_common.ros_interface import ensure_local_discovery

ensure_local_discovery()

import numpy as np  # noqa: E402
from builtin_interfaces.msg import Duration  # noqa: E402
from geometry_msgs.msg import Point  # noqa: E402
import rclpy  # noqa: E402
from rclpy.action import ActionServer, CancelResponse, GoalResponse  # noqa: E402
from rclpy.callback_groups import ReentrantCallbackGroup  # noqa: E402
from rclpy.executors import MultiThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy  # noqa: E402
from rclpy.wait_for_message import wait_for_message  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint  # noqa: E402
from visualization_msgs.msg import Marker, MarkerArray  # noqa: E402

from contact_aware_msgs.action import PlanReach  # noqa: E402

from contact_aware_common import ros_interface as ri  # noqa: E402
from contact_aware_common import parameters  # noqa: E402
from contact_aware_common.config import load_robot, load_scene  # noqa: E402

from .planner import PlanRequest, ReachPlanner  # noqa: E402

R = PlanReach.Result

SCHEMA = Path(__file__).resolve().parent / "params" / "planner.yaml"


class PlannerNode(Node):
    def __init__(self):
        super().__init__("contact_aware_planner")
        v = parameters.declare_from(self, SCHEMA)  # params/planner.yaml: types, ranges, read-only
        gp = lambda n: getattr(v, n)  # noqa: E731
        self.scene = load_scene(gp("scene"))
        self.robot = load_robot(gp("robot") or self.scene.robot)
        self.planner = ReachPlanner.from_parameters(self.robot, self.scene, gp)
        self.default_time_limit = float(gp("default_time_limit"))
        self.state_wait = float(gp("state_wait"))
        self.lock = threading.Lock()
        cb = ReentrantCallbackGroup()
        self.pub_markers = self.create_publisher(MarkerArray, ri.PLANNER_MARKERS, 1)
        latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL)
        self.pub_trajectory = self.create_publisher(JointTrajectory, ri.PLANNED_TRAJECTORY, latched)
        # the start state is read by a node of its own that no executor spins (see _start_state)
        self._state_reader = rclpy.create_node(f"{self.get_name()}_state_reader", context=self.context)
        self._state_lock = threading.Lock()
        self.action = ActionServer(self, PlanReach, ri.PLAN_REACH, execute_callback=self._execute,
                                   goal_callback=lambda g: GoalResponse.ACCEPT,
                                   cancel_callback=lambda g: CancelResponse.ACCEPT, callback_group=cb)
        self.get_logger().info(f"contact-aware planner for {self.robot.name} in scene '{self.scene.name}'")

    def _start_state(self):
        """The current joint positions and the stamp of their message, taken when a goal
        arrives (None, None if none came within ``state_wait``), by ``wait_for_message`` on a
        private node that no executor spins. A permanent 1 kHz subscription on this node kept
        the idle planner at a whole core; a per-goal one, destroyed while another thread of
        the multi-threaded executor built its wait set, crashed the executor."""
        deadline = time.monotonic() + self.state_wait
        with self._state_lock:
            while (left := deadline - time.monotonic()) > 0:
                ok, msg = wait_for_message(JointState, self._state_reader, ri.JOINT_STATES,
                                           qos_profile=ri.STATE_SUB_QOS, time_to_wait=left)
                q = ri.joint_positions(msg, self.robot.joint_names) if ok else None
                if q is not None:
                    return q, msg.header.stamp
        return None, None

    def destroy_node(self):
        self._state_reader.destroy_node()
        return super().destroy_node()

    def _execute(self, handle):
        g = handle.request
        frame = g.target_pose.header.frame_id
        if len(g.joint_goal) == 0 and frame not in ("", self.robot.base_frame, "world"):
            handle.abort()
            return R(error_code=R.INVALID_GOAL, message=f"unknown frame '{frame}' (plan in {self.robot.base_frame})")
        q_start, start_stamp = self._start_state()
        if q_start is None:
            handle.abort()
            return R(error_code=R.INVALID_GOAL, message="no joint state received: the start state is unknown")
        pose = g.target_pose.pose
        req = PlanRequest(
            position=np.array([pose.position.x, pose.position.y, pose.position.z]),
            orientation=np.array([pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w]),
            joint_goal=np.array(g.joint_goal, float) if len(g.joint_goal) else None,
            mode=int(g.mode), time_limit=g.time_limit if g.time_limit > 0 else self.default_time_limit,
            optimize_goal=bool(g.optimize_goal), seed=int(g.seed))

        def feedback(stage, iterations, tree_size, best_cost, elapsed):
            handle.publish_feedback(PlanReach.Feedback(stage=stage, iterations=int(iterations),
                                                       tree_size=int(tree_size),
                                                       best_cost=float(best_cost), elapsed=float(elapsed)))

        with self.lock:  # one plan at a time
            res = self.planner.plan(q_start.copy(), req, feedback=feedback,
                                    cancelled=lambda: handle.is_cancel_requested)
        out = R(error_code=res.code, message=res.message, mode=int(res.mode),
                max_band_stretch=float(res.max_band_stretch), path_cost=float(res.path_cost),
                planning_time=float(res.planning_time))
        if res.code == R.SUCCESS:
            jt = JointTrajectory(joint_names=list(self.robot.joint_names))
            jt.header.frame_id = self.robot.base_frame
            for t, q, v in zip(res.times, res.positions, res.velocities):
                sec = int(t)
                jt.points.append(JointTrajectoryPoint(positions=q.tolist(), velocities=v.tolist(),
                                                      time_from_start=Duration(sec=sec, nanosec=int((t - sec) * 1e9))))
            out.trajectory = jt
            jt.header.stamp = start_stamp  # the state it starts from: no clock of the planner's
            self.pub_trajectory.publish(jt)
            self._publish_markers(res)
            handle.succeed()
        elif res.code == R.CANCELED:
            handle.canceled()
        else:
            handle.abort()
        self.get_logger().info(f"plan: {res.message} ({res.planning_time:.2f} s)")
        return out

    def _publish_markers(self, res):
        ma = MarkerArray()
        ma.markers.append(Marker(action=Marker.DELETEALL))
        ee = Marker(ns="ee_path", id=0, type=Marker.LINE_STRIP, action=Marker.ADD)
        ee.header.frame_id = self.robot.base_frame
        ee.scale.x = 0.005
        ee.color.g, ee.color.a = 1.0, 1.0
        ee.pose.orientation.w = 1.0
        for q in res.positions:
            p = self.planner.ev.ps.ee_position(q)
            ee.points.append(Point(x=float(p[0]), y=float(p[1]), z=float(p[2])))
        ma.markers.append(ee)
        states = self.planner.ev.band_states(res.positions[-1], res.sides)
        for i, st in enumerate(states):
            m = Marker(ns="bands_at_goal", id=i, type=Marker.LINE_STRIP, action=Marker.ADD)
            m.header.frame_id = self.robot.base_frame
            m.scale.x = 0.008
            m.color.r, m.color.a = 1.0, 1.0
            m.pose.orientation.w = 1.0
            m.points = [Point(x=float(p[0]), y=float(p[1]), z=float(p[2])) for p in st.path]
            ma.markers.append(m)
        self.pub_markers.publish(ma)


def _spin(node):
    ex = MultiThreadedExecutor(num_threads=3)
    ex.add_node(node)
    ex.spin()


def main(args=None):
    return ri.run_node(PlannerNode, "contact_aware_planner", spin=_spin, args=args)

if __name__ == "__main__":
    sys.exit(main())
