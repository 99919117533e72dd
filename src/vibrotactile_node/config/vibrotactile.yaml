# Parameters of vibrotactile_node (seed 001 chapter 7: ViPro; seed 002: chest haptic display),
# set for this workspace's ViPro task: the planar Panda (joints 2 and 4) moving its tool over
# the 30 x 50 cm area in the x-z plane of panda_link0 (srl_bringup/subjects/vipro.py).
# Run: vibrotactile_node --ros-args --params-file config/vibrotactile.yaml
#      -r robot/joint_states:=/panda/joint_states -r robot/end_effector:=/panda/end_effector
#      -r robot/contacts:=/panda/contacts
/**:
  ros__parameters:
    autostart: true
    publish_rate: 100.0                     # Hz
    # kinematic: pairs encode end-effector x, z; dynamic: torques of Panda joints 2 and 4
    encoding: kinematic
    # Motor pairs (A: positive values, B: negative values), seed 001 fig. 7.3, right leg.
    motor_ids: ['1A', '1B', '2A', '2B']
    motor_locations: ['vastus lateralis', 'biceps femoris', 'gastrocnemius lateralis',
                      'gastrocnemius medialis']
    # Pair 1 (1A/1B) encodes x, pair 2 (2A/2B) z: the task area x 0.35..0.65 m (30 cm) by
    # z 0.15..0.65 m (50 cm), both motors off at its centre (the robot's start).
    kinematic.axes: ['x', 'z']
    kinematic.minimum: [0.35, 0.15]         # m
    kinematic.centre: [0.5, 0.4]            # m
    kinematic.maximum: [0.65, 0.65]         # m
    # Pair 1 encodes J2, pair 2 J4: the Panda's gravity torques over the task area (the
    # extremes over the whole 30 x 50 cm, rounded out to 0.1 N m; the seed adjusts the range to
    # "the minimum and maximum values achievable"), centres at the midpoints.
    dynamic.joints: ['panda_joint2', 'panda_joint4']
    dynamic.minimum: [-50.7, 16.0]          # N m
    dynamic.centre: [-27.55, 19.2]          # N m (midpoints)
    dynamic.maximum: [-4.4, 22.4]           # N m
    range_calibration_file: ''              # .npz from compute_calibration; overrides the ranges
    duty_cycle_min: 0.25                    # fraction of T, just off the centre (0.9 V)
    duty_cycle_max: 0.85                    # fraction of T, at the range ends (3.06 V)
    # Both motors off within 5 % of a half-range of the centre (x 7.5 mm, z 12.5 mm): a robot
    # resting on the centre line must not fire duty_cycle_min for its last 0.1 mm of offset.
    dead_band: 0.05
    pwm_period: 0.001                       # s, T of eq. 7.1
    supply_voltage: 3.6                     # V, V_A of eq. 7.1
    duty_cycle_rate_limit: 10.0             # 1/s
    input_timeout: 0.2                      # s, robot state older than this (node clock) is stale
    time_jump_tolerance: 1.0                # s, stamps ahead of the node clock / jumps back beyond it
    stale_ramp_time: 0.5                    # s
    # The motors vibrate while the robot moves and stop when it stops (seed 001 7.3.2): still
    # once the end effector stayed within still_distance of one point for still_time.
    stop_when_still: true
    still_distance: 0.001                   # m
    still_time: 0.2                         # s
    publish_vipro: true                     # false: the chest display only
    catch_trial: false                      # set true at run time to play a catch trial
    catch_trial_seed: 0
    catch_trial_frequency: 0.5              # Hz
    catch_trial_amplitude: 1.0
    tactor_angle_min: 0.17453292519943295   # rad (10 deg)
    tactor_angle_max: 1.3962634015954636    # rad (80 deg)
    range_of_motion: 0.4                    # m
    tactor_joint: ''                        # '' : the end effector's distance from rest_position
    tactor_joint_rest: 0.0                  # m or rad, with tactor_joint
    rest_position: [0.5, 0.0, 0.4]          # m, the task area's centre (the robot's start)
    rest_position_from_first_pose: false    # true: the first pose received is the rest
    tactor_rate_limit: 5.0                  # 1/s
    make_intensity: 1.0
    break_intensity: 0.4
    pulse_duration: 0.25                    # s
