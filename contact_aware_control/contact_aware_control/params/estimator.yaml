# Parameters of the stiffness estimator (generate_parameter_library's schema format).
stiffness_estimator:
  robot:
    type: string
    default_value: panda
    description: "robot file: a name in config/robots/ or a path to a robot YAML file"
    read_only: true
    validation:
      not_empty<>: []
  force_source:
    type: string
    default_value: measured
    description: "measured: the contact forces of /contacts/measured; joint_torque: their NNLS split of the external joint torques"
    read_only: true
    validation:
      one_of<>: [[measured, joint_torque]]
  interval:
    type: int
    default_value: 10
    description: "ticks between the two samples of one RLS regression (the increments rise above the noise)"
    read_only: true
    validation:
      bounds<>: [1, 1000]
  forgetting:
    type: double
    default_value: 0.98
    description: "RLS forgetting factor"
    read_only: true
    validation:
      bounds<>: [0.5, 1.0]
  displacement_noise:
    type: double
    default_value: 1.0e-4
    description: "m, no update while |Ju dq| is below it (excitation gate)"
    read_only: true
    validation:
      gt<>: [0.0]
  force_noise:
    type: double
    default_value: 0.05
    description: "N, the force measurement's noise"
    read_only: true
    validation:
      gt<>: [0.0]
  match_radius:
    type: double
    default_value: 0.05
    description: "m, a contact within this distance of one on the same link last tick is the same contact"
    read_only: true
    validation:
      gt<>: [0.0]
  regression:
    type: string
    default_value: force
    description: "compliance: RLS on Ju dq = c (-df), K = 1/c (starts rigid); force: RLS on -df = K Ju dq (stiffness_estimation)"
    read_only: true
    validation:
      one_of<>: [[compliance, force]]
  variance:
    type: string
    default_value: sample
    description: "mean: the variance of the window's estimate; sample: the spread of one sample about it (the mean's times the samples averaged)"
    read_only: true
    validation:
      one_of<>: [[mean, sample]]
