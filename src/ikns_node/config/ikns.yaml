# Parameters of ikns_node. Filled in by issue #3.
ikns_node:
  ros__parameters:
    use_sim_time: false
