# Parameters of the simulator node (generate_parameter_library's schema format).
franka_sim_bridge:
  scene:
    type: string
    default_value: stowing
    description: "scene file: a name in config/scenes/ or a path; empty: the robot alone"
    read_only: true
  robot:
    type: string
    default_value: ""
    description: "robot file; empty: the scene's robot (panda without a scene)"
    read_only: true
  mode:
    type: string
    default_value: realtime
    description: "realtime: 1 kHz on the wall clock, as a robot; lockstep: one step per command, /clock published"
    read_only: true
    validation:
      one_of<>: [[realtime, lockstep]]
  rate:
    type: double
    default_value: 1000.0
    description: "Hz, control rate (joint states, commands)"
    read_only: true
    validation:
      bounds<>: [100.0, 10000.0]
  substeps:
    type: int
    default_value: 0
    description: "physics steps per control period; 0: from the stiffest band (simulator.stable_substeps)"
    read_only: true
    validation:
      bounds<>: [0, 1000]
  lockstep_timeout:
    type: double
    default_value: 0.5
    description: "s of wall time a lockstep state waits for its command before the step goes on with the last one (counted as a timeout)"
    read_only: true
    validation:
      gt<>: [0.0]
  lockstep_wait_first_command:
    type: bool
    default_value: true
    description: "lockstep: publish the first state again until a first command arrives"
    read_only: true
  lockstep_idle_period:
    type: double
    default_value: 0.0
    description: "lockstep: s of wall time a step takes at least while no goal of idle_action is accepted or executing (the arm holds; the simulated run is the same, only slower in wall time, and the cores are left to the planner); 0: off"
    read_only: true
    validation:
      bounds<>: [0.0, 1.0]
  idle_action:
    type: string
    default_value: /contact_aware_controller/execute_trajectory
    description: "lockstep_idle_period: the action whose goals make the simulator busy (its _action/status topic)"
    read_only: true
  communication_reflex_periods:
    type: int
    default_value: 20
    description: "realtime: after this many consecutive control periods without a new command, while the last command moved the target, the arm is stopped with the robot's communication_constraints_violation; 0: off"
    read_only: true
    validation:
      bounds<>: [0, 100000]
  home:
    type: double_array
    default_value: []
    description: "rad, start configuration; empty: the robot file's home (else one value per joint)"
    read_only: true
    validation:
      size_lt<>: [8]
  apply_pose_error:
    type: bool
    default_value: true
    description: "place the cabinet and the bands at the scene's true pose (nominal + pose_error)"
    read_only: true
  torque_bias:
    type: double_array
    default_value: []
    description: "N m, bias of the external joint torques; empty: the robot file's external_torque_sensor.bias (else one value per joint)"
    read_only: true
    validation:
      size_lt<>: [8]
  torque_noise_std:
    type: double
    default_value: -1.0
    description: "N m, standard deviation of the external joint torques' white noise (before the filter); negative: the robot file's"
    read_only: true
    validation:
      gt_eq<>: [-1.0]
  torque_filter_cutoff:
    type: double
    default_value: -1.0
    description: "Hz, cutoff of the external joint torques' first-order low-pass (tau_ext_hat_filtered); 0: none; negative: the robot file's"
    read_only: true
    validation:
      gt_eq<>: [-1.0]
  seed:
    type: int
    default_value: 0
    description: "seed of the torque noise"
    read_only: true
  viewer_rate:
    type: double
    default_value: 30.0
    description: "Hz of /joint_states (for viewers)"
    read_only: true
    validation:
      gt<>: [0.0]
  aux_rate:
    type: double
    default_value: 100.0
    description: "Hz of the pose and wrench topics"
    read_only: true
    validation:
      gt<>: [0.0]
  contacts_rate:
    type: double
    default_value: 1000.0
    description: "Hz of /sim/contacts and the external torques"
    read_only: true
    validation:
      gt<>: [0.0]
  duration:
    type: double
    default_value: 0.0
    description: "simulated s, then the node exits; 0: until shutdown"
    read_only: true
    validation:
      gt_eq<>: [0.0]
  render_png:
    type: string
    default_value: ""
    description: "write a rendered frame of the scene at start to this file"
    read_only: true
  frames_dir:
    type: string
    default_value: ""
    description: "write rendered frames of the run into this directory"
    read_only: true
  frame_period:
    type: double
    default_value: 1.0
    description: "simulated s between rendered frames"
    read_only: true
    validation:
      gt<>: [0.0]
