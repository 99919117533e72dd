# Parameters of emg_node. Filled in by issue #5.
emg_node:
  ros__parameters:
    use_sim_time: false
