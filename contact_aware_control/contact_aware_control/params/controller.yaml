# Parameters of the contact-aware controller (generate_parameter_library's schema format; loaded
# by contact_aware_common.parameters). Every parameter is read once, at start: read_only.
contact_aware_controller:
  robot:
    type: string
    default_value: panda
    description: "robot file: a name in config/robots/ or a path to a robot YAML file"
    read_only: true
    validation:
      not_empty<>: []
  law:
    type: string
    default_value: qp
    description: "control law: qp (the contact-aware QP), plain (joint impedance tracking, the baseline) or nullspace (null-space force regulation, a baseline)"
    read_only: true
    validation:
      one_of<>: [[qp, plain, nullspace]]
  force_limit:
    type: double
    default_value: 15.0
    description: "f_max (N): the bound on every contact force, for goals whose force_limit is 0"
    read_only: true
    validation:
      gt<>: [0.0]
  force_margin:
    type: double
    default_value: 0.05
    description: "the QP bounds the predicted force at (1 - force_margin) f_max, a reserve for the contact delay and the linear model's error"
    read_only: true
    validation:
      bounds<>: [0.0, 0.5]
  velocity_scale:
    type: double
    default_value: 1.0
    description: "fraction of the joint velocity limits that bounds the command's step per tick"
    read_only: true
    validation:
      gt<>: [0.0]
      lt_eq<>: [1.0]
  eps:
    type: double
    default_value: 1.0e-4
    description: "QP regularisation weight of the command change (rad^-2)"
    read_only: true
    validation:
      gt<>: [0.0]
  goal_tolerance:
    type: double
    default_value: 0.01
    description: "rad, largest joint error at which a goal is reached, for goals whose goal_tolerance is 0"
    read_only: true
    validation:
      gt<>: [0.0]
  position_tolerance:
    type: double
    default_value: 0.005
    description: "m, largest end-effector distance from its position at the goal configuration at which a goal is reached (with goal_tolerance)"
    read_only: true
    validation:
      gt<>: [0.0]
  state_timeout:
    type: double
    default_value: 0.1
    description: "s, a joint state older than this (node clock) makes the controller hold"
    read_only: true
    validation:
      gt<>: [0.0]
  contacts_timeout:
    type: double
    default_value: 0.05
    description: "s, contacts older than this relative to the joint state make the controller hold"
    read_only: true
    validation:
      gt<>: [0.0]
  status_decimation:
    type: int
    default_value: 10
    description: "ControllerStatus every this many ticks"
    read_only: true
    validation:
      gt_eq<>: [1]
  stuck_time:
    type: double
    default_value: 1.0
    description: "s without progress at the force limit that end a goal with STUCK"
    read_only: true
    validation:
      gt<>: [0.0]
  settle_timeout:
    type: double
    default_value: 5.0
    description: "s after the trajectory's end without reaching the goal that end it with STUCK"
    read_only: true
    validation:
      gt<>: [0.0]
  hold_timeout:
    type: double
    default_value: 5.0
    description: "s held in a row for the inputs (no contact information, stale or rejected input) that end a goal with FAULT"
    read_only: true
    validation:
      gt<>: [0.0]
  nullspace_force:
    type: double
    default_value: 5.0
    description: "N, the force the nullspace baseline regulates to"
    read_only: true
    validation:
      gt_eq<>: [0.0]
  velocity_feedforward:
    type: bool
    default_value: true
    description: "aim ahead by the joint impedance's lag Kq^-1 Dq dq_ref"
    read_only: true
  force_tolerance:
    type: double
    default_value: 1.1
    description: "a measured force above force_tolerance x f_max during a goal is a violation: FORCE_LIMIT_EXCEEDED, never SUCCESS"
    read_only: true
    validation:
      gt_eq<>: [1.0]
  max_qp_failures:
    type: int
    default_value: 50
    description: "consecutive ticks on which the QP failed (and the controller held at the measured state) that end a goal with QP_FAILED"
    read_only: true
    validation:
      gt_eq<>: [1]
  stiffness_confidence:
    type: double
    default_value: 2.0
    description: "z: the QP uses the stiff end K + z sd(K) of each stiffness estimate"
    read_only: true
    validation:
      bounds<>: [0.0, 10.0]
  restricted_link_force:
    type: double
    default_value: 2.0
    description: "N, bound on a contact of a link outside band_contact_links with anything but the cabinet"
    read_only: true
    validation:
      gt_eq<>: [0.0]
  band_load_bound:
    type: bool
    default_value: true
    description: "a band touching several links is bounded by its whole load (its contacts' sum), not link by link"
    read_only: true
  max_contact_force:
    type: double
    default_value: 200.0
    description: "N, larger contact forces in an estimate are clamped to it (contact_input.admit)"
    read_only: true
    validation:
      gt<>: [0.0]
  max_contact_distance:
    type: double
    default_value: 2.0
    description: "m from the base, farther contacts make the estimate rejected"
    read_only: true
    validation:
      gt<>: [0.0]
  max_contacts:
    type: int
    default_value: 16
    description: "more contacts in an estimate are merged per link and object"
    read_only: true
    validation:
      gt_eq<>: [1]
  scene:
    type: string
    default_value: ""
    description: "scene file (a name in config/scenes/ or a path) whose nominal cabinet the impact bound keeps the robot's approach slow near; empty: no impact bound"
    read_only: true
  impact_distance:
    type: double_array
    default_value: [0.06, 0.06, 0.01]
    description: "m along the cabinet's x, y, z: its pose uncertainty, as the planner's; the approach speed within it is bounded at f_max / impact_impedance"
    read_only: true
    validation:
      fixed_size<>: [3]
      element_bounds<>: [0.0, 0.5]
  impact_impedance:
    type: double
    default_value: 1100.0
    description: "N s/m, Z: peak force of an impact per approach speed (the planner's impact_impedance)"
    read_only: true
    validation:
      gt<>: [0.0]
  impact_brake_time:
    type: double
    default_value: 0.1
    description: "s, T_brake: outside the uncertainty the approach speed may grow by distance / T_brake"
    read_only: true
    validation:
      gt<>: [0.0]
  impact_zone:
    type: double
    default_value: 0.05
    description: "m beyond the uncertainty within which the robot's surface gets impact-bound rows"
    read_only: true
    validation:
      gt<>: [0.0]
