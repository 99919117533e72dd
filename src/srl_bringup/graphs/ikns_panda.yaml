description: >-
  HMI swap (issue 16): the IKNS decoder drives the Panda's last joint (seed 000 exp. 4, the
  pouring task: velocity mapping, -30..30 deg/s). Rule: remap the command topic and bind the
  decoder's DoF with command_dofs (joint_velocity mode binds 'velocity' by default). Calibrate
  first (`python -m srl_bringup calibrate ikns SESSION out/swap/ikns.npz`; a missing file starts
  the decoder uncalibrated, holding), then play a session.
nodes:
  - package: ikns_node
    executable: ikns_node
    name: ikns_node
    params_files: [pkg://ikns_node/config/ikns.yaml]
    parameters: {calibration_file: out/swap/ikns.npz, output_mapping: velocity}
    remappings: {srl/command: /srl/command/ikns}
  - package: sim_robots
    executable: panda
    name: panda
    params_files: [pkg://sim_robots/config/panda.yaml]
    parameters: {mode: joint_velocity, command_dofs: [velocity]}
    remappings: {srl/command: /srl/command/ikns}
