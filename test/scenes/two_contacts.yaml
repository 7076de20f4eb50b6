# Test scene: the vertical band of band_push.yaml and, further along the sweep of joint 1, a
# rigid wall whose face is square to the hand's motion. The cabinet frame is turned by 0.9 rad
# about z so that the wall is an axis-aligned box in it; the band is given in the same frame.
scene:
  name: two_contacts
  robot: panda
  cabinet:
    pose: [0.0, 0.0, 0.0, 0.0, 0.0, 0.9]
    pose_error: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    boxes:
      - {name: wall, pos: [0.32, 0.045, 0.50], size: [0.30, 0.05, 0.24]}
  bands:
    - name: band
      start: [0.2886, -0.0901, 0.15]
      end:   [0.2886, -0.0901, 0.85]
      stiffness: 200.0
      rest_length: 0.65
      max_length: 0.95
      radius: 0.004
      mass: 0.1
      damping: 0.5
      segments: 16
