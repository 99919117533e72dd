# State of the diaphragmatic-respiration decoder (seed 002, adaptive two-level threshold).

# stamp: time of the newest belt sample used.
std_msgs/Header header

float64 filtered_signal     # belt signal after the Butterworth filter (belt units)
float64 upper_threshold     # mean + 0.5 (max - mean) over the sliding window (belt units)
float64 lower_threshold     # mean - 0.5 (mean - min) over the sliding window (belt units)

uint8 STATE_REST=0          # between the thresholds: hold position
uint8 STATE_FORWARD=1       # above the upper threshold (voluntary expansion): move forward
uint8 STATE_BACKWARD=2      # below the lower threshold (voluntary contraction): move back
uint8 state

# false while the baseline calibration has not finished; then `state` is STATE_REST.
bool calibrated
