description: >-
  HMI swap (issue 16): the gaze/breath decoder drives the extra finger. Its 'extension'
  velocity (FORWARD / BACKWARD of the voluntary breathing) closes and opens the finger; the
  'rotation' DoF is not bound. Its reach feedback is the fingertip pose, published by the
  finger in extra_finger_base: the decoder takes it in that frame (end_effector.frame) and
  moves it into its chest frame with end_effector.transform, the finger base's mounting on the
  body (here an example: 30 cm forward, 20 cm right of the chest origin, axes aligned; measure
  yours). Rule: remap the command topic, bind the DoF with command_dofs, and name the robot's
  pose frame. The session comes in with `play` (baseline, gaze targets, belt).
nodes:
  - package: gaze_breath_node
    executable: gaze_breath_node
    name: gaze_breath_node
    params_files: [pkg://gaze_breath_node/config/gaze_breath.yaml]
    parameters:
      end_effector.frame: extra_finger_base
      end_effector.transform: [0.3, -0.2, 0.0, 0.0, 0.0, 0.0, 1.0]
    remappings: {srl/command: /srl/command/gaze_breath, robot/end_effector: /extra_finger/end_effector}
  - package: sim_robots
    executable: extra_finger
    name: extra_finger
    params_files: [pkg://sim_robots/config/extra_finger.yaml]
    parameters: {command_dofs: [extension]}
    remappings: {srl/command: /srl/command/gaze_breath}
