# Parameters of lsl_inlet (srl_devices; defaults). Keyed /** so the node keeps them under any
# name (-r __node:=...); all read-only at run time (the device is opened from them).
/**:
  ros__parameters:
    kind: emg
    stream_name: ''
    stream_type: EMG           # the EMG amplifier's stream (one of stream_name/stream_type is needed)
    channel_count: 192
    nominal_rate: 2048.0
    rate_tolerance: 0.02
    chunk_size: 64
    poll_rate: 200.0
    stream_timeout: 1.0
    dropout_tolerance: 0.01
    frame_id: emg_grids        # the electrode grids' frame
    lsl_config: ''
