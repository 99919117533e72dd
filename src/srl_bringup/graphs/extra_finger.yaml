description: >-
  Extra finger driven through the command mux. An HMI decoder joins by publishing on the
  mux input of its kind (e.g. the IKNS decoder with remapping srl/command:=srl/mux/ikns).
nodes:
  - package: sim_robots
    executable: command_mux
    name: command_mux
    params_files: [pkg://sim_robots/config/command_mux.yaml]
  - package: sim_robots
    executable: extra_finger
    name: extra_finger
    params_files: [pkg://sim_robots/config/extra_finger.yaml]
