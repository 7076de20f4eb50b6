"""Topic names, QoS profiles and message helpers shared by every node (DESIGN.md section 3)."""
from __future__ import annotations

import os

from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy)

JOINT_STATES = "/franka/joint_states"
JOINT_STATES_MERGED = "/joint_states"
EXTERNAL_TORQUES = "/franka_robot_state_broadcaster/external_joint_torques"
EXTERNAL_WRENCH = "/franka_robot_state_broadcaster/external_wrench_in_base_frame"
CURRENT_POSE = "/franka_robot_state_broadcaster/current_pose"
COMMANDS = "/joint_impedance_controller/commands"
CLOCK = "/clock"
SIM_CONTACTS = "/sim/contacts"
CONTACTS_MEASURED = "/contacts/measured"
CONTACTS_ESTIMATED = "/contacts/estimated"
CONTROLLER_STATUS = "/contact_aware_controller/status"
EXECUTE_TRAJECTORY = "/contact_aware_controller/execute_trajectory"
PLAN_REACH = "/contact_aware_planner/plan_reach"
PLANNER_MARKERS = "/contact_aware_planner/markers"

# Publishers of the robot (as the real driver): reliable, a short queue.
STATE_PUB_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                           history=HistoryPolicy.KEEP_LAST, durability=DurabilityPolicy.VOLATILE)
# Franka's broadcaster publishes these best effort.
BEST_EFFORT_PUB_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT,
                                 history=HistoryPolicy.KEEP_LAST)
# State subscribers: best effort, depth 1 (matches reliable and best-effort publishers).
STATE_SUB_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT,
                           history=HistoryPolicy.KEEP_LAST)
# Commands: reliable so that no command of a lockstep loop is lost.
COMMAND_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                         history=HistoryPolicy.KEEP_LAST)
CLOCK_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT,
                       history=HistoryPolicy.KEEP_LAST)


def ensure_local_discovery():
    """DDS discovery stays on this machine unless the user chose otherwise (DESIGN.md 6)."""
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")


def stamp_from_seconds(t: float):
    from builtin_interfaces.msg import Time

    sec = int(t // 1)
    return Time(sec=sec, nanosec=int(round((t - sec) * 1e9)) % 1_000_000_000)


def seconds_from_stamp(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9
