"""Topic names, QoS profiles and message helpers shared by every node (README, "Architecture")."""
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
SIM_BANDS = "/sim/bands"
SIM_FAULT = "/sim/fault"  # std_msgs/String, latched: the simulator stopped the arm (physics fault)
CONTACTS_MEASURED = "/contacts/measured"
CONTACTS_ESTIMATED = "/contacts/estimated"
CONTROLLER_STATUS = "/contact_aware_controller/status"
EXECUTE_TRAJECTORY = "/contact_aware_controller/execute_trajectory"
PLAN_REACH = "/contact_aware_planner/plan_reach"
PLANNER_MARKERS = "/contact_aware_planner/markers"
PLANNED_TRAJECTORY = "/contact_aware_planner/planned_trajectory"  # last successful plan, latched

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
# Faults: reliable and latched, so that a late subscriber (the demo, a recorder) still sees them.
FAULT_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                       history=HistoryPolicy.KEEP_LAST, durability=DurabilityPolicy.TRANSIENT_LOCAL)
CLOCK_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT,
                       history=HistoryPolicy.KEEP_LAST)


def ensure_local_discovery():
    """DDS discovery stays on this machine unless the user chose otherwise (README, "Quick start")."""
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")


def stamp_from_seconds(t: float):
    from builtin_interfaces.msg import Time

    sec = int(t // 1)
    return Time(sec=sec, nanosec=int(round((t - sec) * 1e9)) % 1_000_000_000)


def seconds_from_stamp(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def run_node(make_node, name, *, spin=None, on_exit=None, args=None) -> int:
    """The ``main`` of every node: init, build the node (a configuration error is printed and
    exits with 2, nothing started), spin until Ctrl-C or shutdown, clean up. ``spin(node)``
    defaults to ``rclpy.spin``; ``on_exit(node)`` runs before the node is destroyed."""
    import sys

    import rclpy
    from rclpy.executors import ExternalShutdownException

    from .config import ConfigError

    rclpy.init(args=args)
    try:
        node = make_node()
    except (ConfigError, ValueError, OSError) as e:
        print(f"{name}: {e}", file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    try:
        (spin or rclpy.spin)(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if on_exit is not None:
            on_exit(node)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0
