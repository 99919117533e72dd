# A target that gaze can select: a sphere in the targets' frame.
string id
geometry_msgs/Point position   # m, centre
float64 radius                 # m, selection radius around the centre
