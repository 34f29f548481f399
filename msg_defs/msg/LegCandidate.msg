# One candidate ownship leg of the leg advice (ppf_tma_msgs/srv/AdviseLeg,
# docs/ros.md#leg-advice): from `start` the ownship turns at `turn_rate_deg_s` to `course_deg`
# (on it at `turn_end`), then holds that course, at its present speed, to the horizon.

# the leg's course, degrees clockwise from true north, [0, 360)
float64 course_deg
# the turn rate, degrees per second: positive to starboard (clockwise), negative to port, 0 when
# the ownship is on that course already
float64 turn_rate_deg_s
# when the turn starts and ends (the tracker's clock: odometry stamps)
builtin_interfaces/Time start
builtin_interfaces/Time turn_end
# the predicted range 1-sigma at the horizon of the worst contact, metres (the ranking's
# criterion by default): from the Fisher information of the bearings the leg will bring
# added to the information of each contact's present solution
float64 predicted_range_sigma_m
# the predicted log-determinant of the worst contact's Fisher information (the det_fim
# criterion; larger is better)
float64 log_det_fim
# each contact's predicted range 1-sigma, metres, in the order of the response's contact_ids
float64[] contact_range_sigma_m
# the closest the leg comes to a contact's predicted track, metres
float64 min_range_m
# true when that is below the request's min_range_m (such a leg ranks after every other)
bool too_close
