description: >-
  HMI swap (issue 16): the gaze/breath decoder drives the Panda in Cartesian mode: its
  'extension' velocity moves the tool along x of panda_link0 (1 = linear_speed), the
  'rotation' DoF and the other Cartesian axes are not bound. Its reach feedback is the tool
  pose, published in panda_link0: the decoder takes it in that frame (end_effector.frame) and
  moves it into its chest frame with end_effector.transform, the Panda base's placement (here
  an example: 50 cm right of and 30 cm below the chest origin, axes aligned; measure yours).
  Rule: remap the command topic, bind the DoF with command_dofs, and name the robot's pose
  frame. The session comes in with `play`.
nodes:
  - package: gaze_breath_node
    executable: gaze_breath_node
    name: gaze_breath_node
    params_files: [pkg://gaze_breath_node/config/gaze_breath.yaml]
    parameters:
      end_effector.frame: panda_link0
      end_effector.transform: [0.0, -0.5, -0.3, 0.0, 0.0, 0.0, 1.0]
    remappings: {srl/command: /srl/command/gaze_breath, robot/end_effector: /panda/end_effector}
  - package: sim_robots
    executable: panda
    name: panda
    params_files: [pkg://sim_robots/config/panda.yaml]
    parameters: {mode: cartesian, command_dofs: [extension, '', '', '', '', '']}
    remappings: {srl/command: /srl/command/gaze_breath}
