# Parameters of command_mux (defaults from the seeds).
# Keyed /** (any node name); use_sim_time is left to the user. All rows are read-only at run
# time (the mux is built from them at start).
/**:
  ros__parameters:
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
