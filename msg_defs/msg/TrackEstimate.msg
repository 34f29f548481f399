# The tracker's estimate of one contact after one bearing.

# stamp = the bearing's stamp, frame_id = the world frame (ENU, REP 103)
std_msgs/Header header
string contact_id
# filter that produced the estimate: "ppf" or "pf"
string filter
# absolute target state [x, vx, y, vy]: ENU metres (x east, y north) and m/s
float64[4] state
# covariance of state, row-major 4x4, from the particle cloud
float64[16] covariance
# range from the ownship to the estimated target, metres
float64 range
# bearing from the ownship to the estimated target, radians clockwise from true north
float64 bearing
# target course over ground, radians clockwise from true north
float64 course
# target speed over ground, m/s
float64 speed
uint32 particles
# number of bearings the filter has used for this contact
uint32 scans
bool valid
string status
