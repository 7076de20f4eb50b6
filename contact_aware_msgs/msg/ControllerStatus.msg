# Status of the contact-aware controller, published every tick or decimated.

uint8 MODE_IDLE=0
uint8 MODE_TRACKING=1
uint8 MODE_HOLDING=2
uint8 MODE_FAULT=3

std_msgs/Header header
uint8 mode
string message
float64[] q                 # measured joint positions (rad)
float64[] q_ref             # reference joint positions (rad)
float64[] q_cmd             # commanded joint positions (rad)
float64[] contact_forces    # measured contact normal forces (N), one per contact
float64[] predicted_forces  # QP prediction f' for the next tick (N)
float64 max_contact_force   # N
float64 force_limit         # f_max (N)
float64 tracking_error      # ||q_ref - q|| (rad)
float64 qp_solve_time       # s
float64 tick_compute_time   # s, state in -> command out
uint64 ticks
uint64 late_ticks
# QP tick counts since the node started:
uint64 relaxed_ticks        # solved with a soft row in use: the contact model contradicted the
                            # hard rows f' >= 0 or f' <= max(f, f_max) (control_qp)
uint64 retried_ticks        # the first solve did not succeed within its budget; the retry ran
uint64 infeasible_ticks     # a solve ended PRIMAL_INFEASIBLE (the problem is always feasible)
uint64 failed_ticks         # the law failed (QP not solved): held at the measured state
int8 qp_status
