# Parameters of gaze_breath_node (seed 002 defaults; see src/gaze_breath_node/README.md).
/**:
  ros__parameters:
    autostart: true
    frame_id: chest                 # gaze rays, targets and end-effector pose (x fwd, y left, z up)
    belt:
      sample_rate: 512.0            # Hz (BrainVision respiration belt)
      rate_tolerance: 0.01
      # limits: [0.0, 65535.0]      # ADC range [low, high]: samples at or beyond it are saturated (unset: not checked)
    filter:
      type: lowpass                 # the seed says high-pass; see DESIGN.md
      cutoff: [25.6]                # Hz
      order: 2
    thresholds:
      criterion: voluntary          # held steps (default) or seed: the seed's formula, for comparison
      window: 20.0                  # s, sliding window of the adaptive thresholds
      update_period: 0.1            # s
      hysteresis: 0.0               # off (seed criterion)
      min_state_duration: 0.0       # s, off
      baseline_margin: 1.5          # seed criterion
    voluntary:                      # the held-step criterion (see README), tidal amplitudes and s
      margin: 1.25                  # thresholds from the rest level
      step_speed: 3.0               # /s: a step, not a breath or a drift
      plateau_window: 0.13          # s
      plateau_band: 0.03
      settle_time: 0.6              # s: a sigh is still rising then
      release: 0.5
      slew_limit: 40.0              # /s over 10 ms: faster is a tug on the belt
      refractory: 3.0               # s the rest level does not learn after a manoeuvre
      max_hold: 15.0                # s: longer is a new belt level
    quality:
      window: 10.0                  # s
      clip_fraction: 0.02           # clipped / saturated share that raises the flag (and refuses a baseline)
      clip_run: 4                   # equal samples at a rail
      flat_window: 5.0              # s
      flat_level: 0.05              # tidal amplitudes
    baseline:
      required: true
      min_duration: 5.0             # s
      min_breaths: 3
      statistics: robust            # breath-by-breath medians; range: max / min (first build)
    gaze:
      dwell_time: 0.5               # s
      tolerance: 0.0                # m
      min_confidence: 0.5
      lock_while_moving: true       # the gaze does not change the selection while the arm moves
    auto_target: false              # true: simplified planar XRA (ur/target's target; until then the first)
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
