# A block of multichannel samples from one sensor (HD-EMG grids, respiration belt).
#
# Sensors are sent in chunks, not sample by sample: one message per block keeps the
# per-message overhead of DDS off the sample rate.

# stamp: acquisition time of the FIRST sample of the block; sample k is at
# stamp + k / sample_rate. frame_id: the sensor (e.g. "emg_grids", "belt").
std_msgs/Header header

float64 sample_rate     # Hz, nominal rate of the device
uint32 channel_count    # C
uint32 sample_count     # S
uint64 sequence         # block counter from the source, +1 per block; a gap means a drop

# Optional names of the C channels (empty: channels are 0..C-1 in the device's order).
string[] channel_names

# Row-major S x C block: data[s * C + c] is sample s of channel c. Units: volts for EMG,
# the device's unit for other sensors (stated in the driver's documentation).
float64[] data
