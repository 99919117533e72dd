description: >-
  HMI swap (issue 16): the IKNS decoder drives the planar XRA. Rule: remap the command topic
  and bind the decoder's DoF with the robot's command_dofs. IKNS's radius mapping (position,
  0..1 = the sphere radius 0-100 cm of seed 000 exp. 1) sets the band extension across its
  40 cm; the rotation is not driven (''). Calibrate first (`python -m srl_bringup calibrate ikns
  SESSION out/swap/ikns.npz`; a missing file starts the decoder uncalibrated, holding, and it
  calibrates from the phase markers of a played session), then play a session.
nodes:
  - package: ikns_node
    executable: ikns_node
    name: ikns_node
    params_files: [pkg://ikns_node/config/ikns.yaml]
    parameters: {calibration_file: out/swap/ikns.npz, output_mapping: radius}
    remappings: {srl/command: /srl/command/ikns}
  - package: sim_robots
    executable: planar_xra
    name: planar_xra
    params_files: [pkg://sim_robots/config/planar_xra.yaml]
    parameters: {command_dofs: ['', radius]}
    remappings: {srl/command: /srl/command/ikns}
