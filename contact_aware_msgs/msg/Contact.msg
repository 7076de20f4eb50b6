# One contact between the robot surface and the environment.
# The normal is the direction of the force the environment applies to the robot.

uint8 SOURCE_GROUND_TRUTH=0   # simulator ground truth (a perfect tactile skin)
uint8 SOURCE_TACTILE=1        # a tactile sensor
uint8 SOURCE_JOINT_TORQUE=2   # estimated from external joint torques

std_msgs/Header header
string link                   # robot link in contact, e.g. panda_link5
string object                 # band or cabinet part; empty if unknown
uint8 source
geometry_msgs/Point position  # contact point on the robot surface, base frame (m)
geometry_msgs/Vector3 normal  # unit vector, force on the robot
float64 force                 # normal force (N), >= 0
float64 stiffness             # contact normal stiffness (N/m); inf = rigid, nan = unknown
float64 stiffness_variance    # variance of the stiffness estimate ((N/m)^2); nan = unknown
