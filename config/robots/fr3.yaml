# Franka Research 3. Limits from Franka's FR3 datasheet. The simulator uses the Panda meshes of
# example-robot-data (same kinematics) with the joints renamed fr3_joint*.
robot:
  name: fr3
  description:
    package: example-robot-data
    urdf: robots/panda_description/urdf/panda.urdf
    rename_prefix: {from: panda_, to: fr3_}
  joint_names: [fr3_joint1, fr3_joint2, fr3_joint3, fr3_joint4, fr3_joint5, fr3_joint6, fr3_joint7]
  link_names: [fr3_link0, fr3_link1, fr3_link2, fr3_link3, fr3_link4, fr3_link5, fr3_link6, fr3_link7, fr3_link8, fr3_hand]
  base_frame: fr3_link0
  ee_frame: fr3_hand_tcp
  limits:
    position_lower: [-2.7437, -1.7837, -2.9007, -3.0421, -2.8065, 0.5445, -3.0159]
    position_upper: [ 2.7437,  1.7837,  2.9007, -0.1518,  2.8065, 4.5169,  3.0159]
    velocity: [2.62, 2.62, 2.62, 2.62, 5.26, 4.18, 5.26]
    effort: [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0]
  impedance:
    stiffness: [600.0, 600.0, 600.0, 600.0, 250.0, 150.0, 50.0]
    damping: [50.0, 50.0, 50.0, 50.0, 30.0, 25.0, 15.0]
  armature: [0.1, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1]
  home: [0.0, -0.785398, 0.0, -2.356194, 0.0, 1.570796, 0.785398]
  band_contact_links: [fr3_link3, fr3_link4, fr3_link5, fr3_link6, fr3_link7, fr3_hand]
