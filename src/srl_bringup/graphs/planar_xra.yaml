description: >-
  Planar XRA (rotation, extension) driven through the command mux; the gaze/breath decoder
  joins with remapping srl/command:=srl/mux/gaze_breath.
nodes:
  - package: sim_robots
    executable: command_mux
    name: command_mux
    params_files: [pkg://sim_robots/config/command_mux.yaml]
  - package: sim_robots
    executable: planar_xra
    name: planar_xra
    params_files: [pkg://sim_robots/config/planar_xra.yaml]
