# Which target the gaze has selected (seed 002: dwell-time selection).

# stamp: time of the gaze sample that produced this state. frame_id: frame of `target_position`.
std_msgs/Header header

bool selected                       # false: no target is selected
string target_id                    # id of the selected target (empty when none)
geometry_msgs/Point target_position # m

# Candidate under the gaze and how long the ray has dwelt on it (s); a candidate becomes the
# selection once dwell_time reaches the dwell threshold.
string candidate_id
float64 dwell_time
