# The tuned configuration of the simulated stowing demo, one section per node, in the ROS 2
# parameters-file format: `--ros-args --params-file config/params/stowing.yaml` (each node reads
# its own section). `make demo` passes it to every node; the demo's options (--force-limit,
# --velocity-scale, ...) are passed as -p overrides only when given. Each node's parameter
# schema (params/*.yaml in its package) lists every parameter with its type, range and default.
franka_sim_bridge:
  ros__parameters:
    scene: stowing
    mode: lockstep
    lockstep_timeout: 0.5        # s of wall time a state waits for its command
    lockstep_idle_period: 0.02   # s of wall time a step takes while no trajectory executes: the
                                 # holding loop leaves the cores to the planner
stiffness_estimator:
  ros__parameters:
    force_source: measured       # sensing skin: /contacts/measured remapped to /sim/contacts;
                                 # sensing torque: the contact localiser's /contacts/measured
    interval: 10
    forgetting: 0.98
contact_localizer:
  ros__parameters:
    scene: stowing               # its nominal cabinet and bands give the candidate contacts
contact_aware_controller:
  ros__parameters:
    law: qp
    force_limit: 15.0            # f_max, N
    velocity_scale: 1.0          # the step bound: the trajectory's timing is the planner's
    stiffness_confidence: 2.0
    scene: stowing               # its nominal cabinet: the impact bound's (approach speed near it)
    impact_distance: [0.06, 0.06, 0.01]   # m, = the planner's: the cabinet's pose uncertainty
contact_aware_planner:
  ros__parameters:
    scene: stowing
    velocity_scale: 0.2          # of the joint velocity limits
    collision_margin: 0.03       # m, covers the cabinet's pose error
    impact_distance: [0.06, 0.06, 0.01]   # m, the cabinet's pose uncertainty: impact-safe speed within it
    impact_force: 15.0           # N, = the controller's force_limit
    band_force_limit: 15.0       # N, = the controller's force_limit: a band's load in the band model along a plan
    transition_reaction_time: 0.003
