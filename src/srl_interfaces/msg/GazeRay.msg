# A gaze ray from an eye tracker.

# frame_id: frame in which origin and direction are expressed (e.g. "chest").
std_msgs/Header header

geometry_msgs/Point origin        # m, eye (or cyclopean eye) position
geometry_msgs/Vector3 direction   # gaze direction; non-zero, need not be unit length

# Tracker validity in [0, 1]; 0 during blinks or tracking loss.
float32 confidence
