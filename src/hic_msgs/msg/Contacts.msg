# The arm's contacts with the simulator's scene at one instant (the MuJoCo engine): one entry per contact
# point, the arrays index-aligned. World frame, SI units.

std_msgs/Header header          # stamp = the state the contacts are of; frame_id "world"

string[] links                  # the arm's link (its MuJoCo body) that touches
string[] objects                # the scene object (its geom's name) it touches
geometry_msgs/Point[] positions # the contact point [m] (midway between the two surfaces)
geometry_msgs/Vector3[] forces  # the force the object exerts on the link there [N]: normal + friction
float64[] depths                # how far the two surfaces overlap [m] (positive: penetration)
