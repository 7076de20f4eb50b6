"""Test session set-up shared by every test directory.

DDS stays on this machine (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST) and each pytest session gets
its own ROS_DOMAIN_ID, so that parallel sessions and other ROS graphs never see each other.
Set before anything imports rclpy.
"""
import os
import sys

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_DOMAIN_ID", str(11 + os.getpid() % 90))
os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)
os.environ.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")

pytest_plugins = ["test.ros_fixtures"]
