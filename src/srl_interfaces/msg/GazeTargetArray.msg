# The set of targets gaze can currently select.

# frame_id: frame of every target's position.
std_msgs/Header header
GazeTarget[] targets
