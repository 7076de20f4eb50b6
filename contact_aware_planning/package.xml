<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>contact_aware_planning</name>
  <version>0.1.0</version>
  <description>Contact-aware planning: elastic-band model, null-space goal optimisation, contact-aware BiTRRT (OMPL) and the PlanReach action server.</description>
  <maintainer email="robotics@example.com">Contact-aware team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>trajectory_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>contact_aware_msgs</exec_depend>
  <exec_depend>contact_aware_common</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>pinocchio</exec_depend>
  <exec_depend>proxsuite</exec_depend>
  <!-- the planner's collision scene is a MuJoCo model (planning_scene.py) -->
  <exec_depend>python3-mujoco-pip</exec_depend>
  <!-- OMPL's Python bindings come from the PyPI wheel ompl (requirements.txt); rosdep's ompl key is the C++ 1.x library without them, so no key is declared. -->
  <test_depend>python3-pytest</test_depend>
  <test_depend>contact_aware_control</test_depend>
  <test_depend>franka_sim_bridge</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
