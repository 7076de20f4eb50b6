# Parameters of the contact-aware planner (generate_parameter_library's schema format).
contact_aware_planner:
  scene:
    type: string
    default_value: stowing
    description: "scene file: a name in config/scenes/ or a path; the planner's nominal cabinet and band model"
    read_only: true
    validation:
      not_empty<>: []
  robot:
    type: string
    default_value: ""
    description: "robot file; empty: the scene's robot"
    read_only: true
  default_time_limit:
    type: double
    default_value: 10.0
    description: "s, planning time limit of goals whose time_limit is 0"
    read_only: true
    validation:
      gt<>: [0.0]
  velocity_scale:
    type: double
    default_value: 0.2
    description: "fraction of the joint velocity limits the trajectory is timed at"
    read_only: true
    validation:
      gt<>: [0.0]
      lt_eq<>: [1.0]
  collision_margin:
    type: double
    default_value: 0.03
    description: "m, clearance to the nominal cabinet (covers its pose error)"
    read_only: true
    validation:
      bounds<>: [0.0, 0.2]
  state_wait:
    type: double
    default_value: 5.0
    description: "s to wait for the start state (/franka/joint_states) when a goal arrives"
    read_only: true
    validation:
      gt<>: [0.0]
  impact_distance:
    type: double_array
    default_value: [0.06, 0.06, 0.01]
    description: "m, the cabinet's pose uncertainty in x, y, z: robot points within it of the nominal cabinet move at the impact-safe speed"
    read_only: true
    validation:
      fixed_size<>: [3]
      element_bounds<>: [0.0, 0.5]
  impact_force:
    type: double
    default_value: 15.0
    description: "N, the peak force allowed at an impact near the cabinet (f_max)"
    read_only: true
    validation:
      gt<>: [0.0]
  band_force_limit:
    type: double
    default_value: 15.0
    description: "N, the largest force a band may press the robot with in the band model, at any state of a plan (= the controller's force_limit); 0: no limit"
    read_only: true
    validation:
      gt_eq<>: [0.0]
  impact_impedance:
    type: double
    default_value: 1100.0
    description: "N s/m, peak impact force per unit speed (postprocess.impact_speed)"
    read_only: true
    validation:
      gt<>: [0.0]
  transition_reaction_time:
    type: double
    default_value: 0.003
    description: "s, slows the trajectory before a change of the band's set of touching links (postprocess.transition_speed); 0: off"
    read_only: true
    validation:
      bounds<>: [0.0, 1.0]
