<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>contact_aware_common</name>
  <version>0.1.0</version>
  <description>What simulator, controller and planner share: robot and scene configuration with their files, topic names and QoS, joint-state conversion, the robot's kinematics (pinocchio) and the MuJoCo scene builder.</description>
  <maintainer email="robotics@example.com">Contact-aware team</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>pinocchio</exec_depend>  <!-- with coal: the collision meshes of robot_surface -->
  <!-- example-robot-data (the robot description that robot_model and scene_builder load): no rosdep key in Jazzy; it comes from the PyPI wheel example-robot-data (requirements.txt). -->
  <!-- scene_builder imports mujoco. The packages that import scene_builder (franka_sim_bridge, contact_aware_planning) declare python3-mujoco-pip, so that a controller-only install does not pull MuJoCo. -->
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
