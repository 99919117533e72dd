# Parameters of gaze_breath_node (seed 002 defaults; see src/gaze_breath_node/README.md).
gaze_breath_node:
  ros__parameters:
    use_sim_time: false
    autostart: true
    frame_id: chest                 # gaze rays, targets and end-effector pose (x fwd, y left, z up)
    belt:
      sample_rate: 512.0            # Hz (BrainVision respiration belt)
      rate_tolerance: 0.01
    filter:
      type: lowpass                 # the seed says high-pass; see DESIGN.md
      cutoff: [25.6]                # Hz
      order: 2
    thresholds:
      window: 20.0                  # s, sliding window of the adaptive thresholds
      update_period: 0.1            # s
      hysteresis: 0.0               # off
      min_state_duration: 0.0       # s, off
      baseline_margin: 1.5
    baseline:
      required: true
      min_duration: 5.0             # s
    gaze:
      dwell_time: 0.5               # s
      tolerance: 0.0                # m
      min_confidence: 0.5
    auto_target: false              # true: simplified planar XRA (first target, then ur/target's)
    xra:
      base_position: [0.10, 0.0, 0.0]  # m, in frame_id (sim_robots planar_xra default)
      heading: 0.0                  # deg
      rotation_span: 36.0           # deg
    command:
      speed: 1.0                    # 1 = full speed (8.5 cm/s on the XRA)
      arrival_tolerance: 0.002      # m
      approach_distance: 0.01       # m: FORWARD slows linearly inside it (no chatter)
      require_end_effector: true
    input_timeout: 0.5              # s
    time_jump_tolerance: 1.0        # s
    watchdog_period: 0.1            # s
