# The tracker's estimate of one contact after one bearing.

# stamp = the bearing's stamp, frame_id = the tracker's world_frame (ENU, REP 103)
std_msgs/Header header
string contact_id
# filter that produced the estimate: the tracker's `filter` parameter, one of
# ppf | pf | ekf | mpekf | rpekf | ukf
string filter
# absolute target state [x, vx, y, vy]: ENU metres (x east, y north) and m/s
float64[4] state
# covariance of state, row-major 4x4 (m^2, m^2/s, m^2/s^2), as the filter gives it:
# pf, ppf: the particle cloud's weighted covariance about its weighted mean (ppf: weights =
# the water-poured probabilities of the possibility weights; with the ppf's MAP estimate the
# state is a particle, not that mean); ekf, ukf: the filter's covariance; mpekf: mapped from
# modified polar coordinates (first order); rpekf: the Gaussian mixture's covariance (the
# spread of its range bank included). The ownship is taken as exact, so it is also the
# covariance of the state relative to the ownship.
float64[16] covariance
# range from the ownship to the estimated target, metres
float64 range
# bearing from the ownship to the estimated target, radians clockwise from true north
float64 bearing
# target course over ground, radians clockwise from true north
float64 course
# target speed over ground, m/s
float64 speed
# particles in the contact's filter (ppf, pf); 0 for the Kalman filters
uint32 particles
# number of bearings the filter has used for this contact
uint32 scans
# false when state or covariance is not finite: do not use the estimate (status says why)
bool valid
# "initialised" (first bearing: the prior from that bearing, range prior_range_m),
# "tracking" (later bearings), or the problem when valid is false ("non-finite estimate")
string status
