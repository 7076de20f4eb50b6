"""What the simulator, the controller and the planner share: robot and scene configuration
(``config``), node parameters (``parameters``), topic names, QoS and message helpers
(``ros_interface``), the robot's kinematics (``robot_model``) and the MuJoCo scene builder
(``scene_builder``, the only module that needs MuJoCo)."""
