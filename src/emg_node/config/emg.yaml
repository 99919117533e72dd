# Parameters of emg_node (seed 001, chapter 6). Every parameter is declared with a
# descriptor and range; see src/emg_node/README.md.
/**:
  ros__parameters:
    # Channel layout (grid-major): the seed's 3 grids of 8x8 electrodes (OT Bioelettronica
    # GR10MM0808). Presets: GR10MM0808, GR08MM1305, GR04MM1305, HD08MM1305, HD04MM1305,
    # HD10MM0808, HD10MM0804, HD05MM0804; or ROWSxCOLS; or grids of electrode_grid_file
    # (format and the presets' channel tables: electrode_grids.yaml beside this file).
    electrode_grids: [GR10MM0808, GR10MM0808, GR10MM0808]
    electrode_grid_file: ''
    sample_rate: 2048.0
    # Preprocessing: 4th-order Butterworth band-pass 20-500 Hz, RMS over 125 ms.
    filter_order: 4
    band_low_hz: 20.0
    band_high_hz: 500.0
    rms_window_s: 0.125
    rms_hop_s: 0.015625
    mean_window_s: 0.0625
    # Bad channels: explicit list plus automatic detection against grid neighbours (robust
    # ratio statistics, 50/60 Hz line share, spectrum), see the README.
    bad_channel_ratio: 2.0
    bad_channel_robust_z: 3.5
    bad_channel_dead_ratio: 0.1
    bad_channel_line_fraction: 0.3
    bad_channel_spectrum_ratio: 1.3
    # Calibration. dof_directions per DoF: both | positive | negative | none.
    dof_directions: [both, both]
    nmf_layers: 100
    nmf_max_iter: 400
    nmf_seed: 0
    rest_threshold_sigma: 3.0
    min_active_fraction: 0.2
    extreme_percentile: 95.0
    c_min_fraction: 0.1
    c_max_fraction: 0.9
    max_synergy_condition: 100.0
    min_direction_selectivity: 0.6666666666666666
    calibrate_from_markers: true
    max_calibration_s: 600.0
    calibration_file: ''
    # Output.
    v_max: 1.0
    publish_envelope: true
    input_timeout: 0.25
    time_jump_tolerance: 1.0  # s: a block stamped further ahead of the node clock is dropped
