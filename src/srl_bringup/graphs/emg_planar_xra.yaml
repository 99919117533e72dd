description: >-
  HMI swap (issue 16): the HD-EMG decoder's two DoFs drive the planar XRA, dof1 the base
  rotation and dof2 the band extension (both velocities, 1 = the axis's full speed). Rule:
  remap the command topic and bind the decoder's DoFs with command_dofs. Calibrate first
  (`python -m srl_bringup calibrate emg SESSION out/swap/emg.npz`; a missing file starts the
  decoder uncalibrated, holding, and it calibrates from the phase markers of a played session).
nodes:
  - package: emg_node
    executable: emg_node
    name: emg_node
    params_files: [pkg://emg_node/config/emg.yaml]
    parameters: {calibration_file: out/swap/emg.npz}
    remappings: {srl/command: /srl/command/emg}
  - package: sim_robots
    executable: planar_xra
    name: planar_xra
    params_files: [pkg://sim_robots/config/planar_xra.yaml]
    parameters: {command_dofs: [dof1, dof2]}
    remappings: {srl/command: /srl/command/emg}
