# Parameters of extra_finger, planar_xra, panda and command_mux (defaults from the seeds).
# Each robot maps command DoFs to its axes: command_dofs (one DoF name per axis, '' = not
# driven), command_scales, command_signs (+1/-1). Position-mode DoFs set a target across the
# axis range; velocity-mode DoFs move it, 1 = the axis's max speed.
extra_finger:
  ros__parameters:
    use_sim_time: false
    control_rate: 100.0          # Hz
    input_timeout: 0.2        # s, node clock
    max_command_age: 0.5         # s
    command_dofs: [closure]      # IKNS closure (0 open .. 1 closed)
    command_scales: [1.0]
    command_signs: [1.0]
    max_speed: 2.0               # closure/s
    time_constant: 0.05          # s
    max_aperture: 0.10           # m
    object_width: 0.0            # m, 0: no object
    grasp_tolerance: 0.02
    finger_length: 0.09          # m
    frame_id: extra_finger_base
planar_xra:
  ros__parameters:
    use_sim_time: false
    control_rate: 100.0
    input_timeout: 0.2
    max_command_age: 0.5
    command_dofs: [rotation, extension]   # gaze/breath HMI
    command_scales: [1.0, 1.0]
    command_signs: [1.0, 1.0]
    rotation_span: 36.0          # deg (seed 002)
    rotation_speed: 30.0         # deg/s (not in the seed)
    extension_range: 0.40        # m (seed 002)
    extension_speed: 0.085       # m/s (seed 002)
    extension_resolution: 0.004  # m (seed 002)
    base_position: [0.10, 0.0, 0.0]   # m, chest frame
    reach_offset: 0.05           # m
    aim_at_command_target: false
    target_ids: ['']
    target_positions: [0.0, 0.0, 0.0]
    target_radii: [0.05]
    command_target_radius: 0.05  # m (seed 002 target sphere radius)
    frame_id: chest
panda:
  ros__parameters:
    use_sim_time: false
    mode: joint_velocity         # joint_velocity | planar | cartesian
    control_rate: 100.0          # Hz, publishing
    internal_rate: 1000.0        # Hz, integration
    input_timeout: 0.2
    max_command_age: 0.5
    command_dofs: [velocity]     # IKNS velocity on the last joint (pouring task)
    command_scales: [1.0]
    command_signs: [1.0]
    single_joint: 7
    single_joint_speed: 30.0     # deg/s (seed 000 experiment)
    planar_speed: 0.5            # rad/s
    move_duration: 4.0           # s (seed 001 ch. 7)
    linear_speed: 0.10           # m/s
    angular_speed: 0.5           # rad/s
    joint_limit_margin: 0.1      # rad (MoveIt Servo)
    initial_positions: [0.0, -0.7853981633974483, 0.0, -2.356194490192345, 0.0, 1.5707963267948966, 0.7853981633974483]
    damping: 0.05
    damping_threshold: 0.05
    slow_condition: 17.0         # MoveIt Servo lower_singularity_threshold
    halt_condition: 30.0         # MoveIt Servo hard_stop_singularity_threshold
    frame_id: panda_link0
command_mux:
  ros__parameters:
    use_sim_time: false
    input_names: [gaze_breath, emg, ikns]
    input_topics: [srl/mux/gaze_breath, srl/mux/emg, srl/mux/ikns]
    input_priorities: [30, 20, 10]
    input_timeouts: [0.2, 0.2, 0.2]   # s, <= the robots' input_timeout
    input_groups: ['', '', '']
    input_renames: ['', '', '']
    group_names: [rotation, extension, closure, velocity, position, emg]
    group_dofs: [rotation, extension, closure, velocity, 'orientation,radius', 'dof1,dof2']
    lock_priority: 100
    lock_timeout: 0.0
    hold_period: 0.05            # s, hold (valid = false) period with no input selected
    check_period: 0.01           # s, staleness checks
    max_command_age: 0.5
