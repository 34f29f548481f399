# A bearing measurement to one contact, from a sonar or a simulator.
# The stamp of the header is the time of the measurement.

uint8 TRUE_NORTH=0  # bearing is clockwise from true north
uint8 RELATIVE=1    # bearing is clockwise from the ownship's bow (relative to its heading)

std_msgs/Header header
string contact_id
# Bearing to the contact, radians, clockwise from true north (atan2(east, north)) when
# reference is TRUE_NORTH, clockwise from the bow when RELATIVE.
float64 bearing
# 1-sigma bearing uncertainty, radians; 0 means "use the tracker's bearing_sigma_deg".
float64 sigma
uint8 reference
