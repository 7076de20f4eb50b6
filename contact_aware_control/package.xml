<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>contact_aware_control</name>
  <version>0.1.0</version>
  <description>Contact-aware control QP, online contact-stiffness estimation and contact force measurement; controller and estimator nodes. Loads no MuJoCo.</description>
  <maintainer email="robotics@example.com">Contact-aware team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>contact_aware_msgs</exec_depend>
  <exec_depend>contact_aware_common</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>proxsuite</exec_depend>
  <test_depend>python3-pytest</test_depend>
  <!-- the ROS-free closed-loop tests run against the simulator core -->
  <test_depend>franka_sim_bridge</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
