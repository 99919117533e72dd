# Parameters of gaze_breath_node. Filled in by issue #4.
gaze_breath_node:
  ros__parameters:
    use_sim_time: false
