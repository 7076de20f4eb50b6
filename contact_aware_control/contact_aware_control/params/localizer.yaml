# Parameters of the contact localiser (generate_parameter_library's schema format).
contact_localizer:
  robot:
    type: string
    default_value: panda
    description: "robot file: a name in config/robots/ or a path to a robot YAML file"
    read_only: true
    validation:
      not_empty<>: []
  scene:
    type: string
    default_value: stowing
    description: "scene file (config/scenes/ name or path): the nominal cabinet boxes and the bands' model give the candidate contacts"
    read_only: true
    validation:
      not_empty<>: []
  candidate_distance:
    type: double
    default_value: 0.04
    description: "m, a link within this distance of a nominal cabinet box or of the modelled band is a candidate (the cabinet's pose uncertainty plus a margin)"
    read_only: true
    validation:
      bounds<>: [0.0, 0.2]
  refresh_states:
    type: int
    default_value: 0
    description: "joint states between two refreshes of the candidates (the band model and the box distances), in the state callback; 0: refreshed continuously in a child process, off the per-state path; in between they move with their links"
    read_only: true
    validation:
      bounds<>: [0, 1000]
  force_threshold:
    type: double
    default_value: 1.0
    description: "N, a candidate with a smaller force is not reported"
    read_only: true
    validation:
      gt_eq<>: [0.0]
  detection_torque:
    type: double
    default_value: 0.5
    description: "N m, a bias-free torque residual of smaller norm is noise: no contact"
    read_only: true
    validation:
      gt_eq<>: [0.0]
  regularization:
    type: double
    default_value: 1.0e-3
    description: "rho of the NNLS, (N m / N)^2: the weight of ||f||^2 against the torque residual (N m)^2, which picks the smaller forces where candidates explain the torque alike (> 0: the problem is then strictly convex)"
    read_only: true
    validation:
      gt<>: [0.0]
  prune_torque:
    type: double
    default_value: 0.5
    description: "N m, a localised contact whose removal leaves at most this much more torque unexplained (over all removals) is dropped and its force goes to the others: the fewest contacts that explain the torque; 0: NNLS's spread as it is"
    read_only: true
    validation:
      gt_eq<>: [0.0]
  merge_rigid_links:
    type: bool
    default_value: false
    description: "true: a band contact on a link outside the robot's band_contact_links that moves rigidly with one inside it (a finger, behind joint 7 with the hand) is published on that link (the hand), at the same point, so the controller bounds it at f_max, not at restricted_link_force (README: more runs reach the goal, and fewer are safe); false: on the finger"
    read_only: true
  particle_filter:
    type: bool
    default_value: false
    description: "true: which candidates touch is chosen by a contact particle filter over contact sets (the fewest contacts that explain the torques, tracked over states: contact_particle_filter), instead of NNLS over all candidates and the pruning of prune_torque"
    read_only: true
  filter_particles:
    type: int
    default_value: 16
    description: "particles (contact sets) of the particle filter"
    read_only: true
    validation:
      bounds<>: [1, 1000]
  filter_states:
    type: int
    default_value: 5
    description: "joint states between two steps of the particle filter; in between only the published set's forces are solved"
    read_only: true
    validation:
      bounds<>: [1, 1000]
  candidate_points:
    type: int
    default_value: 1
    description: "surface points per link and object offered as candidates: the nearest, then spread over the part of the link near the object (the particle filter moves over them; NNLS spreads a force over them)"
    read_only: true
    validation:
      bounds<>: [1, 20]
  cone_angle:
    type: double
    default_value: 0.5
    description: "rad, the force of a candidate may tilt this far from the model's normal (a band or cabinet displaced by its pose error); 0: the model's normal only"
    read_only: true
    validation:
      bounds<>: [0.0, 1.2]
  tare_states:
    type: int
    default_value: 300
    description: "joint states averaged at start (robot at rest, nothing within reach) for the torque bias"
    read_only: true
    validation:
      bounds<>: [1, 100000]
  bias_time_constant:
    type: double
    default_value: 5.0
    description: "s, time constant of the bias tracking while no candidate exists (free space)"
    read_only: true
    validation:
      gt<>: [0.0]
  torque_timeout:
    type: double
    default_value: 0.05
    description: "s, external torques older than this (joint-state time) are stale: nothing is published"
    read_only: true
    validation:
      gt<>: [0.0]
