# A bearing measurement to one contact, from a sonar or a simulator.
# The stamp of the header is the time of the measurement; frame_id names the sensor (its mount
# on the ownship, see the tracker's sensor mounts) or the ownship's body frame.

uint8 TRUE_NORTH=0  # bearing is clockwise from true north
uint8 RELATIVE=1    # bearing is clockwise from the ownship's bow (relative to its heading)
uint8 CONICAL=2     # towed line array: the cone angle from the array's forward axis, [0, pi],
                    # the same for a contact to port and its mirror to starboard

std_msgs/Header header
string contact_id
# Bearing to the contact, radians: clockwise from true north (atan2(east, north)) when
# reference is TRUE_NORTH, clockwise from the bow when RELATIVE, the cone angle in [0, pi]
# from the array's forward axis (0 = ahead along the axis, pi = astern) when CONICAL.
float64 bearing
# 1-sigma bearing uncertainty, radians; 0 means "use the tracker's bearing_sigma_deg".
# A line array's cone angle widens towards endfire: sigma(theta) ~ sigma_broadside / sin(theta).
float64 sigma
uint8 reference
