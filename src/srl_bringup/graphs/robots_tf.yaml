description: >-
  For RViz on a ROS machine with apt (robot_state_publisher is not on PyPI): the three robots
  on the full system's command topics (/srl/command/<hmi>), a robot_state_publisher for each
  (TF from its joint states and the URDF the robot publishes, given by description_of) and the
  gaze/breath marker relay. Run the decoders of full_system.yaml beside it, or play a bag with
  the /srl/command/<hmi> topics. RViz: fixed frame chest (XRA), extra_finger_base or
  panda_link0; RobotModel on /<robot>/robot_description; MarkerArray on /<robot>/markers and
  /gaze_breath_markers/markers.
nodes:
  - package: sim_robots
    executable: extra_finger
    name: extra_finger
    params_files: [pkg://sim_robots/config/extra_finger.yaml]
    remappings: {srl/command: /srl/command/ikns}
  - package: sim_robots
    executable: planar_xra
    name: planar_xra
    params_files: [pkg://sim_robots/config/planar_xra.yaml]
    remappings: {srl/command: /srl/command/gaze_breath}
  - package: sim_robots
    executable: panda
    name: panda
    params_files: [pkg://sim_robots/config/panda.yaml]
    parameters: {mode: planar, command_dofs: [dof1, dof2], command_scales: [1.0, 1.0], command_signs: [1.0, 1.0]}
    remappings: {srl/command: /srl/command/emg}
  - package: robot_state_publisher
    executable: robot_state_publisher
    name: extra_finger_state_publisher
    description_of: extra_finger
    remappings: {joint_states: /extra_finger/joint_states,
                 robot_description: /extra_finger_state_publisher/robot_description}
  - package: robot_state_publisher
    executable: robot_state_publisher
    name: planar_xra_state_publisher
    description_of: planar_xra
    remappings: {joint_states: /planar_xra/joint_states,
                 robot_description: /planar_xra_state_publisher/robot_description}
  - package: robot_state_publisher
    executable: robot_state_publisher
    name: panda_state_publisher
    description_of: panda
    remappings: {joint_states: /panda/joint_states,
                 robot_description: /panda_state_publisher/robot_description}
  - package: srl_bringup
    executable: gaze_breath_markers
    name: gaze_breath_markers
