# State of the elastic bands of a scene (simulator ground truth), one entry per band.
std_msgs/Header header
string[] names
float64[] length        # current length along the band (m)
float64[] rest_length   # unstretched length (m)
float64[] max_length    # L_max: a longer band is an unsafe state (m)
float64[] tension       # axial force stiffness * (length - rest_length), >= 0 (N)
