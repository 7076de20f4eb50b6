<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>contact_aware_bringup</name>
  <version>0.1.0</version>
  <description>Demo, trials, recorder, player, report and benchmarks: launches the simulator, estimator, controller and planner nodes and records MCAP bags.</description>
  <maintainer email="robotics@example.com">Contact-aware team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>unique_identifier_msgs</exec_depend>
  <exec_depend>contact_aware_msgs</exec_depend>
  <exec_depend>contact_aware_common</exec_depend>
  <exec_depend>contact_aware_control</exec_depend>
  <exec_depend>contact_aware_planning</exec_depend>
  <exec_depend>franka_sim_bridge</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-pil</exec_depend>
  <!-- mcap-ros2-support brings mcap with it -->
  <exec_depend>mcap-ros2-support</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
