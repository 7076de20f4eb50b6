# Franka Emika Panda. Limits from Franka's datasheet (robot and interface specifications),
# equal to the example-robot-data URDF. One source of truth for simulator, controller, planner.
robot:
  name: panda
  description:
    package: example-robot-data            # PyPI package (cmeel prefix share/example-robot-data)
    urdf: robots/panda_description/urdf/panda.urdf
  joint_names: [panda_joint1, panda_joint2, panda_joint3, panda_joint4, panda_joint5, panda_joint6, panda_joint7]
  link_names: [panda_link0, panda_link1, panda_link2, panda_link3, panda_link4, panda_link5, panda_link6, panda_link7, panda_link8, panda_hand]
  base_frame: panda_link0
  ee_frame: panda_hand_tcp
  limits:
    position_lower: [-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973]   # rad
    position_upper: [ 2.8973,  1.7628,  2.8973, -0.0698,  2.8973,  3.7525,  2.8973]   # rad
    velocity: [2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61]                           # rad/s
    effort: [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0]                                # Nm
  # Joint impedance tau = Kq (q_cmd - q) - Dq dq + g(q) (franka_ros2 joint impedance example gains)
  impedance:
    stiffness: [600.0, 600.0, 600.0, 600.0, 250.0, 150.0, 50.0]    # Nm/rad
    damping: [50.0, 50.0, 50.0, 50.0, 30.0, 25.0, 15.0]            # Nms/rad
  # Simulator-only: reflected rotor inertia of the drives (kg m^2).
  armature: [0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1]
  home: [0.0, -0.785398, 0.0, -2.356194, 0.0, 1.570796, 0.785398]
  # Links allowed to touch an elastic band (docs/method.md, M6: band model validity): the arm and the
  # hand housing, not the fingers.
  band_contact_links: [panda_link3, panda_link4, panda_link5, panda_link6, panda_link7, panda_hand]
