# The shared command: what any HMI decoder asks of any supernumerary robotic limb.
#
# Every decoder (IKNS, EKNS, gaze + respiration, HD-EMG) publishes this on /srl/command;
# every simulated or real robot consumes it, mapping command DoFs to its own joints by
# parameters. Swapping HMIs is a topic remap.

# stamp: time of the newest sensor sample this command was decoded from (not of publication),
# so latency and replay are exact. frame_id: frame of `target` (e.g. the chest frame).
std_msgs/Header header

# Which HMI produced the command.
string source
string SOURCE_IKNS=ikns
string SOURCE_EKNS=ekns
string SOURCE_GAZE_BREATH=gaze_breath
string SOURCE_EMG=emg
string SOURCE_MUX=mux

# Per-DoF semantics of `values`.
uint8 MODE_POSITION=0   # normalised position in [0, 1] (e.g. finger closure: 0 open, 1 closed)
uint8 MODE_VELOCITY=1   # normalised velocity in [-1, 1] (1 = the robot's full speed)

# One entry per commanded DoF; the three arrays have the same length.
string[] dof_names      # what each DoF means, e.g. "closure", "extension", "rotation"
uint8[] dof_modes       # MODE_* per DoF
float64[] values        # normalised value per DoF, inside the range of its mode

# false: the decoder has no valid output (not calibrated, stale or bad input); the robot
# must hold and must not act on `values`.
bool valid
# Decoder confidence in [0, 1] (1 when the decoder has no notion of confidence).
float32 confidence

# Optional target point (gaze selection), in header.frame_id, metres.
bool has_target
string target_id
geometry_msgs/Point target
