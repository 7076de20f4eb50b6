# Test scene: one vertical band in free space beside the robot; turning joint 1 sweeps the
# wrist and hand into it. A box far behind the robot (the scene format needs a cabinet).
scene:
  name: band_push
  robot: panda
  cabinet:
    pose: [-0.8, 0.0, 0.0, 0.0, 0.0, 0.0]
    pose_error: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    boxes:
      - {name: block, pos: [0.0, 0.0, 0.1], size: [0.2, 0.2, 0.2]}
  bands:
    - name: band
      start: [1.05, 0.17, 0.15]
      end:   [1.05, 0.17, 0.85]
      stiffness: 200.0
      rest_length: 0.65
      max_length: 0.95
      radius: 0.004
      mass: 0.1
      damping: 0.5
      segments: 16
