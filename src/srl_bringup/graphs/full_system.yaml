description: >-
  The full system: IKNS -> extra finger, gaze/breath -> planar XRA, HD-EMG -> Panda (planar,
  dof1/dof2 on J2/J4), vibrotactile feedback from the Panda. Each HMI drives its robot on its
  own command topic (/srl/command/<hmi>), so the three pairs run side by side without the mux.
  The decoders load calibration files from out/fullrun/ (write them first with
  `python -m srl_bringup calibrate ikns|emg SESSION out/fullrun/<hmi>.npz`; a missing file
  starts the decoder uncalibrated, holding). The sessions come in with `play`.
nodes:
  - package: ikns_node
    executable: ikns_node
    name: ikns_node
    params_files: [pkg://ikns_node/config/ikns.yaml]
    parameters: {calibration_file: out/fullrun/ikns.npz, output_mapping: closure}
    remappings: {srl/command: /srl/command/ikns}
  - package: sim_robots
    executable: extra_finger
    name: extra_finger
    params_files: [pkg://sim_robots/config/sim_robots.yaml]
    remappings: {srl/command: /srl/command/ikns}
  - package: gaze_breath_node
    executable: gaze_breath_node
    name: gaze_breath_node
    params_files: [pkg://gaze_breath_node/config/gaze_breath.yaml]
    remappings: {srl/command: /srl/command/gaze_breath, robot/end_effector: /planar_xra/end_effector}
  - package: sim_robots
    executable: planar_xra
    name: planar_xra
    params_files: [pkg://sim_robots/config/sim_robots.yaml]
    remappings: {srl/command: /srl/command/gaze_breath}
  - package: emg_node
    executable: emg_node
    name: emg_node
    params_files: [pkg://emg_node/config/emg.yaml]
    parameters: {calibration_file: out/fullrun/emg.npz}
    remappings: {srl/command: /srl/command/emg}
  - package: sim_robots
    executable: panda
    name: panda
    params_files: [pkg://sim_robots/config/sim_robots.yaml]
    parameters: {mode: planar, command_dofs: [dof1, dof2], command_scales: [1.0, 1.0], command_signs: [1.0, 1.0]}
    remappings: {srl/command: /srl/command/emg}
  - package: vibrotactile_node
    executable: vibrotactile_node
    name: vibrotactile_node
    params_files: [pkg://vibrotactile_node/config/vibrotactile.yaml]
    # The planar Panda moves its tool in the x-z plane: the two motor pairs encode x and z.
    parameters:
      kinematic.axes: [x, z]
      kinematic.minimum: [0.35, 0.15]
      kinematic.centre: [0.5, 0.4]
      kinematic.maximum: [0.65, 0.65]
    remappings:
      robot/joint_states: /panda/joint_states
      robot/end_effector: /panda/end_effector
      robot/contacts: /panda/contacts
