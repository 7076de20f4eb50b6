# Test scene: one band in free space in front of the robot, a low box far to the side.
scene:
  name: band_push
  robot: panda
  cabinet:
    pose: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    pose_error: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    boxes:
      - {name: block, pos: [0.0, 0.9, 0.1], size: [0.2, 0.2, 0.2]}
  bands:
    - name: band
      start: [0.45, 0.3, 0.47]
      end:   [0.45, -0.3, 0.47]
      stiffness: 200.0
      rest_length: 0.55
      max_length: 0.80
      radius: 0.004
      mass: 0.1
      damping: 0.5
      segments: 16
