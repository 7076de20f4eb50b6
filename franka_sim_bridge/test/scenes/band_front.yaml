# Test scene: one band in front of the robot at hand height; moving the shoulder and elbow
# forward presses the hand into it. A box far behind the robot (the format needs a cabinet).
scene:
  name: band_front
  robot: panda
  cabinet:
    pose: [-0.8, 0.0, 0.0, 0.0, 0.0, 0.0]
    pose_error: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    boxes:
      - {name: block, pos: [0.0, 0.0, 0.1], size: [0.2, 0.2, 0.2]}
  bands:
    - name: band
      start: [1.25, 0.3, 0.47]
      end:   [1.25, -0.3, 0.47]
      stiffness: 200.0
      rest_length: 0.55
      max_length: 0.80
      radius: 0.004
      mass: 0.1
      damping: 0.5
      segments: 16
