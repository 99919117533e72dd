# Parameters of the Panda (seed 001 ch. 7, seed 000 pouring) (defaults from the seeds).
# mode (joint_velocity | planar | cartesian) and the mode's command_dofs/scales/signs are not
# set here: their defaults follow the mode (sim_robots.parameters.DEFAULT_DOFS), so this
# file serves a Panda in any mode (-p mode:=planar).
# Keyed /** so the node keeps it under any name (-r __node:=left_finger); use_sim_time is left to
# the user (--ros-args -p use_sim_time:=true for bag replay). Every row is read-only at run time
# except command_dofs, command_scales, command_signs, input_timeout, max_command_age and
# marker_rate (sim_robots.parameters.LIVE_ROBOT_PARAMETERS).
# The robot maps command DoFs to its axes: command_dofs (one DoF name per axis, '' = not
# driven), command_scales, command_signs (+1/-1). Position-mode DoFs set a target across the
# axis range; velocity-mode DoFs move it, 1 = the axis's max speed. HMI swap: remap srl/command
# and bind the HMI's DoFs with command_dofs (README.md, "Swapping HMIs").
/**:
  ros__parameters:
    control_rate: 100.0          # Hz, publishing
    internal_rate: 1000.0        # Hz, integration
    input_timeout: 0.2
    max_command_age: 0.5
    single_joint: 7
    single_joint_speed: 30.0     # deg/s (seed 000 experiment)
    planar_speed: 0.5            # rad/s
    move_duration: 4.0           # s (seed 001 ch. 7)
    linear_speed: 0.10           # m/s
    angular_speed: 0.5           # rad/s
    joint_limit_margin: 0.1      # rad (MoveIt Servo)
    initial_positions: [0.0, -0.7853981633974483, 0.0, -2.356194490192345, 0.0, 1.5707963267948966, 0.7853981633974483]
    damping: 0.05
    damping_threshold: 0.05
    slow_condition: 17.0         # MoveIt Servo lower_singularity_threshold
    halt_condition: 30.0         # MoveIt Servo hard_stop_singularity_threshold
    frame_id: panda_link0
