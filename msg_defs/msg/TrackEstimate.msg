# The tracker's estimate of one contact after one bearing.

# stamp = the bearing's stamp, frame_id = the tracker's world_frame (ENU, REP 103)
std_msgs/Header header
string contact_id
# filter that produced the estimate: the tracker's `filter` parameter (ppf | pf | ekf | mpekf |
# rpekf | ukf | mle | ...)
string filter
# absolute target state [x, vx, y, vy]: ENU metres (x east, y north) and m/s
float64[4] state
# covariance of state, row-major 4x4 (m^2, m^2/s, m^2/s^2), as the filter gives it:
# pf, ppf: the particle cloud's weighted covariance about its weighted mean (ppf: weights =
# the water-poured probabilities of the possibility weights; with the ppf's MAP estimate the
# state is a particle, not that mean); ekf, ukf: the filter's covariance; mpekf: mapped from
# modified polar coordinates (first order); rpekf: the Gaussian mixture's covariance (the
# spread of its range bank included); mle: the inverse Fisher information at the solution
# (the prior's and the window's folded information included). The ownship is taken as exact,
# so it is also the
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
# particles in the contact's filter (ppf, pf); 0 for the Kalman filters and mle
uint32 particles
# number of bearings the filter has used for this contact
uint32 scans
# leg of the contact's motion: 0 on its first leg, then 1 more at every leg change (a change of
# course or speed) the filter accepted, 1 less when it withdraws its last change (the bearings
# no longer support it); the status says when the current leg began
uint32 leg
# the estimate's position in WGS84 degrees (NaN when the tracker has no geographic datum)
float64 latitude
float64 longitude
# solution quality: how far the estimate can be trusted (docs/ros.md#solution-quality)
uint8 QUALITY_UNOBSERVABLE=0  # the geometry does not yet fix the range
uint8 QUALITY_CONVERGING=1
uint8 QUALITY_SOLID=2
uint8 quality
# 1-sigma of the range (m), course (rad) and speed (m/s), from the covariance
float64 range_sigma
float64 course_sigma
float64 speed_sigma
# the bearing-rate residual, rad/s: the measured bearing rate minus the solution's
float64 bearing_rate_residual
# towed-array (CONICAL) bearings: true once the left/right ambiguity is resolved (always true
# for TRUE_NORTH and RELATIVE bearings); state and covariance above are the more likely side,
# mirror_state and mirror_covariance the other side's (NaN when there is no mirror)
bool ambiguity_resolved
float64[4] mirror_state
float64[16] mirror_covariance
# false when state or covariance is not finite: do not use the estimate (status says why)
bool valid
# (status stays the last field: a string of varying length followed by aligned fields would
# leave stale bytes in the CDR padding of a reused buffer)
# "initialised" (first bearing: the prior from that bearing, range prior_range_m),
# "tracking" (later bearings), "rejected at initiation" (one of the first init_scans bearings
# that the others outvoted: predicted across, not used), or the problem when valid is false
# ("non-finite estimate")
string status
