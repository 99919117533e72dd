description: >-
  The full system: IKNS -> extra finger, gaze/breath -> planar XRA with the chest haptic
  display of seed 002 (tactor from the XRA's extension, coin pulses from its target contacts),
  HD-EMG -> Panda (planar, dof1/dof2 on J2/J4) with ViPro feedback, EKNS foot -> a second Panda
  (last-joint velocity, the pouring task of seed 000 eq. 4). Each HMI drives its robot on its
  own command topic (/srl/command/<hmi>), so the four pairs run side by side without the mux.
  The decoders load calibration files from out/demo/calibration/ (relative to the working
  directory), where `make demo` writes them (this file is the one place that path is defined:
  the demo reads it from here); by hand: `srl calibrate ikns|emg|ekns SESSION
  out/demo/calibration/<hmi>.npz`. A missing file starts the decoder uncalibrated, holding. The
  sessions come in with `play`.
nodes:
  - package: ikns_node
    executable: ikns_node
    name: ikns_node
    params_files: [pkg://ikns_node/config/ikns.yaml]
    parameters: {calibration_file: out/demo/calibration/ikns.npz, output_mapping: closure}
    remappings: {srl/command: /srl/command/ikns}
  - package: sim_robots
    executable: extra_finger
    name: extra_finger
    params_files: [pkg://sim_robots/config/extra_finger.yaml]
    remappings: {srl/command: /srl/command/ikns}
  - package: gaze_breath_node
    executable: gaze_breath_node
    name: gaze_breath_node
    params_files: [pkg://gaze_breath_node/config/gaze_breath.yaml]
    remappings: {srl/command: /srl/command/gaze_breath, robot/end_effector: /planar_xra/end_effector}
  - package: sim_robots
    executable: planar_xra
    name: planar_xra
    params_files: [pkg://sim_robots/config/planar_xra.yaml]
    remappings: {srl/command: /srl/command/gaze_breath}
  # The chest display (seed 002): the tactor encodes the XRA's extension over its 40 cm range
  # (10 deg retracted, 80 deg fully out), the coin motors its target contacts (make: left,
  # high intensity; break: right, low; 250 ms). vibrotactile_node's seed defaults otherwise
  # (no params file: config/vibrotactile.yaml is the Panda's ViPro task), no ViPro.
  - package: vibrotactile_node
    executable: vibrotactile_node
    name: chest_display
    parameters:
      publish_vipro: false
      tactor_joint: xra_extension
      tactor_joint_rest: 0.0
      range_of_motion: 0.4
    remappings:
      robot/joint_states: /planar_xra/joint_states
      robot/end_effector: /planar_xra/end_effector
      robot/contacts: /planar_xra/contacts
      feedback/haptic_display: /chest_display/haptic_display
      feedback/catch_trial: /chest_display/catch_trial
  - package: emg_node
    executable: emg_node
    name: emg_node
    params_files: [pkg://emg_node/config/emg.yaml]
    parameters: {calibration_file: out/demo/calibration/emg.npz}
    remappings: {srl/command: /srl/command/emg}
  - package: sim_robots
    executable: panda
    name: panda
    params_files: [pkg://sim_robots/config/panda.yaml]
    parameters: {mode: planar, command_dofs: [dof1, dof2], command_scales: [1.0, 1.0], command_signs: [1.0, 1.0]}
    remappings: {srl/command: /srl/command/emg}
  - package: vibrotactile_node
    executable: vibrotactile_node
    name: vibrotactile_node
    # config/vibrotactile.yaml is the planar Panda's task: x and z of its tool plane, the task's
    # J2/J4 torque ranges, motors off when the robot stops.
    params_files: [pkg://vibrotactile_node/config/vibrotactile.yaml]
    remappings:
      robot/joint_states: /panda/joint_states
      robot/end_effector: /panda/end_effector
      robot/contacts: /panda/contacts
  # EKNS (seed 000 eq. 4): the foot's dorsiflexion f = theta / theta-hat drives the last joint's
  # velocity of a second Panda (the pouring task), with the tables' seed defaults (no params
  # file).
  - package: ikns_node
    executable: ekns_node
    name: ekns_node
    parameters: {calibration_file: out/demo/calibration/ekns.npz, output_mapping: velocity}
    remappings: {srl/command: /srl/command/ekns}
  - package: sim_robots
    executable: panda
    name: pouring_panda
    remappings: {srl/command: /srl/command/ekns}
