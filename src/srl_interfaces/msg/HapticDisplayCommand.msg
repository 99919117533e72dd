# Command for the chest haptic display (seed 002, "Haptic feedback display").

std_msgs/Header header

# Tactor servo angle in rad (10..80 deg in the seed), linear in the normalised distance of
# the end effector from its rest position.
float64 tactor_angle

# Drive of the two coin motors now, in [0, 1].
float64 left_intensity
float64 right_intensity

# Pulses that started since the previous command (contact make -> left, break -> right).
VibrationEvent[] events
