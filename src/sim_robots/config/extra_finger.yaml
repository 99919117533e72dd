# Parameters of the extra finger (1 DoF closure) (defaults from the seeds).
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
    control_rate: 100.0          # Hz
    input_timeout: 0.2        # s, node clock
    max_command_age: 0.5         # s
    command_dofs: [closure]      # IKNS closure (0 open .. 1 closed)
    command_scales: [1.0]
    command_signs: [1.0]
    max_speed: 2.0               # closure/s
    time_constant: 0.05          # s
    max_aperture: 0.10           # m
    object_width: 0.0            # m, 0: no object
    grasp_tolerance: 0.02
    finger_length: 0.09          # m
    frame_id: extra_finger_base
