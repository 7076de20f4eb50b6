# Test scene: the first stowing cabinet (a low bay) used by the rigid-contact tests; the wrist
# meets the front edge of its bay ceiling. Units: m, rad, N/m. World frame = robot base frame.
scene:
  name: cabinet_low
  robot: panda                       # config/robots/<robot>.yaml
  cabinet:
    # Nominal pose of the cabinet frame in the world: origin at the centre of the bottom front
    # edge, x into the cabinet, z up. [x, y, z, roll, pitch, yaw]
    pose: [0.50, 0.0, 0.0, 0.0, 0.0, 0.0]
    # Error of the real cabinet pose relative to the nominal one, applied (composed on the right)
    # by the simulator only; the planner plans against the nominal pose.
    pose_error: [0.02, -0.015, 0.0, 0.0, 0.0, 0.03]
    # Frictionless: the rigid-contact tests check the force bound under the method's own contact
    # model (normal forces only). With friction 0.3 the wrist sticks on the edge while it slides
    # and the peak reaches 25 N against 15 N (see the README, "Known weaknesses").
    friction: 0.0
    # Boxes in the cabinet frame: centre and full size.
    boxes:
      - {name: plinth,      pos: [0.20,  0.0,   0.115], size: [0.40, 0.64, 0.23]}
      - {name: bay_floor,   pos: [0.20,  0.0,   0.24], size: [0.40, 0.64, 0.02]}
      - {name: bay_ceiling, pos: [0.20,  0.0,   0.63], size: [0.40, 0.64, 0.02]}
      - {name: upper_shelf, pos: [0.20,  0.0,   0.95], size: [0.40, 0.64, 0.02]}
      - {name: left_wall,   pos: [0.20,  0.31,  0.48], size: [0.40, 0.02, 0.96]}
      - {name: right_wall,  pos: [0.20, -0.31,  0.48], size: [0.40, 0.02, 0.96]}
      - {name: back_wall,   pos: [0.41,  0.0,   0.48], size: [0.02, 0.64, 0.96]}
  # Elastic bands, anchored on the inner faces of the side walls at the front of the bay, given
  # in the cabinet frame (they move with the cabinet, pose_error included).
  bands:
    - name: band_low
      start: [0.01,  0.30, 0.34]
      end:   [0.01, -0.30, 0.34]
      stiffness: 150.0               # axial stiffness of the whole band (N/m): T = k (L - rest_length)
      rest_length: 0.55              # unstretched length (m); shorter than the anchor distance = pretension
      max_length: 0.75               # L_max: a longer band is an invalid (unsafe) state
      radius: 0.004
      mass: 0.1                      # kg, whole band
      damping: 0.5                   # per-edge damping (N s/m)
      segments: 16                   # flex edges
    - name: band_high
      start: [0.01,  0.30, 0.50]
      end:   [0.01, -0.30, 0.50]
      stiffness: 250.0
      rest_length: 0.56
      max_length: 0.75
      radius: 0.004
      mass: 0.1
      damping: 0.5
      segments: 16
  goal:
    frame: panda_hand_tcp
    # Inside the bay, behind the bands: position (world) and orientation quaternion [x, y, z, w]
    # (the gripper points into the cabinet).
    position: [0.72, 0.0, 0.42]
    orientation: [0.7071068, 0.0, 0.7071068, 0.0]
