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
uint64 relaxed_ticks        # ticks whose first QP solve failed (e.g. PRIMAL_INFEASIBLE) and the
                            # retry without f' >= 0 solved, since the node started
int8 qp_status
