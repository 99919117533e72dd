description: >-
  HMI swap (issue 16): the HD-EMG decoder (seed 001 ch. 6, dof1/dof2 velocities) drives the
  extra finger: dof1 opens and closes it (velocity, 1 = its full speed). Rule: remap the
  command topic and bind the decoder's DoF with command_dofs. Calibrate first (`python -m
  srl_bringup calibrate emg SESSION out/swap/emg.npz`; a missing file starts the decoder
  uncalibrated, holding, and it calibrates from the phase markers of a played session).
nodes:
  - package: emg_node
    executable: emg_node
    name: emg_node
    params_files: [pkg://emg_node/config/emg.yaml]
    parameters: {calibration_file: out/swap/emg.npz}
    remappings: {srl/command: /srl/command/emg}
  - package: sim_robots
    executable: extra_finger
    name: extra_finger
    params_files: [pkg://sim_robots/config/extra_finger.yaml]
    parameters: {command_dofs: [dof1]}
    remappings: {srl/command: /srl/command/emg}
