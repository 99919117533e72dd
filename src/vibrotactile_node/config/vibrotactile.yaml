# Parameters of vibrotactile_node. Filled in by issue #6.
vibrotactile_node:
  ros__parameters:
    use_sim_time: false
