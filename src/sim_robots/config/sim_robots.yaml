# Parameters of extra_finger, planar_xra, panda, command_mux. Filled in by issue #7.
extra_finger:
  ros__parameters:
    use_sim_time: false
planar_xra:
  ros__parameters:
    use_sim_time: false
panda:
  ros__parameters:
    use_sim_time: false
command_mux:
  ros__parameters:
    use_sim_time: false
