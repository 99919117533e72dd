description: >-
  ViPro task (seed 001 ch. 7): the Panda in planar mode (joints 2 and 4, minimum-jerk moves
  of 4 s) driven through the command mux by dof1/dof2 (the EMG input, srl/mux/emg), and
  vibrotactile feedback of its end effector in the task plane (x, z of panda_link0) while it
  moves; catch trials on /feedback/catch_trial (std_msgs/Bool).
nodes:
  - package: sim_robots
    executable: command_mux
    name: command_mux
    params_files: [pkg://sim_robots/config/command_mux.yaml]
  - package: sim_robots
    executable: panda
    name: panda
    params_files: [pkg://sim_robots/config/panda.yaml]
    parameters: {mode: planar, command_dofs: [dof1, dof2], command_scales: [1.0, 1.0], command_signs: [1.0, 1.0]}
  - package: vibrotactile_node
    executable: vibrotactile_node
    name: vibrotactile_node
    # config/vibrotactile.yaml is this task's: x, z of the tool plane over the 30 x 50 cm area,
    # the task's J2/J4 torque ranges (encoding:=dynamic), motors off when the robot stops.
    params_files: [pkg://vibrotactile_node/config/vibrotactile.yaml]
    remappings:
      robot/joint_states: /panda/joint_states
      robot/end_effector: /panda/end_effector
      robot/contacts: /panda/contacts
