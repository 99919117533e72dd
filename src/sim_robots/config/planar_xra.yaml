# Parameters of the planar XRA (seed 002) (defaults from the seeds).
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
    control_rate: 100.0
    input_timeout: 0.2
    max_command_age: 0.5
    command_dofs: [rotation, extension]   # gaze/breath HMI
    command_scales: [1.0, 1.0]
    command_signs: [1.0, 1.0]
    rotation_span: 36.0          # deg (seed 002)
    rotation_speed: 30.0         # deg/s (not in the seed)
    extension_range: 0.40        # m (seed 002)
    extension_speed: 0.085       # m/s (seed 002)
    extension_resolution: 0.004  # m (seed 002)
    base_position: [0.10, 0.0, 0.0]   # m, chest frame
    reach_offset: 0.05           # m
    aim_at_command_target: false
    target_ids: ['']
    target_positions: [0.0, 0.0, 0.0]
    target_radii: [0.05]
    command_target_radius: 0.05  # m (seed 002 target sphere radius)
    frame_id: chest
