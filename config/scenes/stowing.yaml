# Warehouse stowing scene: a shelf cabinet in front of the robot, its open bay crossed by two
# elastic bands. Units: m, rad, N/m. World frame = robot base frame (panda_link0).
scene:
  name: stowing
  robot: panda                       # config/robots/<robot>.yaml
  cabinet:
    # Nominal pose of the cabinet frame in the world: origin at the centre of the bottom front
    # edge, x into the cabinet, z up. [x, y, z, roll, pitch, yaw]
    pose: [0.50, 0.0, 0.0, 0.0, 0.0, 0.0]
    # Error of the real cabinet pose relative to the nominal one, applied (composed on the right)
    # by the simulator only; the planner plans against the nominal pose.
    pose_error: [0.02, -0.015, 0.0, 0.0, 0.0, 0.03]
    friction: 0.3                    # Coulomb coefficient robot/cabinet (the simulator's world)
    # Boxes in the cabinet frame: centre and full size.
    boxes:
      - {name: plinth,      pos: [0.20,  0.0,   0.24],  size: [0.40, 0.64, 0.48]}
      - {name: bay_floor,   pos: [0.20,  0.0,   0.49],  size: [0.40, 0.64, 0.02]}
      - {name: bay_ceiling, pos: [0.20,  0.0,   0.88],  size: [0.40, 0.64, 0.02]}
      - {name: upper_shelf, pos: [0.20,  0.0,   1.20],  size: [0.40, 0.64, 0.02]}
      - {name: left_wall,   pos: [0.20,  0.31,  0.61],  size: [0.40, 0.02, 1.22]}
      - {name: right_wall,  pos: [0.20, -0.31,  0.61],  size: [0.40, 0.02, 1.22]}
      - {name: back_wall,   pos: [0.41,  0.0,   0.61],  size: [0.02, 0.64, 1.22]}
  # Elastic bands, anchored on the inner faces of the side walls at the front of the bay, given
  # in the cabinet frame (they move with the cabinet, pose_error included).
  bands:
    - name: band_low
      start: [0.01,  0.30, 0.65]
      end:   [0.01, -0.30, 0.65]
      stiffness: 150.0               # axial stiffness of the whole band (N/m): T = k (L - rest_length)
      rest_length: 0.55              # unstretched length (m); shorter than the anchor distance = pretension
      max_length: 0.85               # L_max: a longer band is an invalid (unsafe) state
      radius: 0.004
      mass: 0.1                      # kg, whole band
      damping: 0.5                   # per-edge damping (N s/m)
      segments: 16                   # flex edges
      friction: 0.5                  # Coulomb coefficient robot/band
    - name: band_high
      start: [0.01,  0.30, 0.83]
      end:   [0.01, -0.30, 0.83]
      stiffness: 250.0
      rest_length: 0.56
      max_length: 0.85
      radius: 0.004
      mass: 0.1
      damping: 0.5
      segments: 16
      friction: 0.5
  goal:
    frame: panda_hand_tcp
    # Inside the bay, behind the bands: position (world) and orientation quaternion [x, y, z, w]
    # (the gripper points into the cabinet).
    position: [0.72, 0.0, 0.64]
    orientation: [0.7071068, 0.0, 0.7071068, 0.0]
