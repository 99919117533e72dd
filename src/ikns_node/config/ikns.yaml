# Parameters of ikns_node (seed 000, section 4; defaults from the seed where it gives them).
# Keyed /** so a renamed node (-r __node:=ikns_left) keeps it, and the EKNS foot decoder (the
# ekns_node executable, or this one with -p mode:=ekns) reads the same file: mode is not set here.
# use_sim_time is left to the user (--ros-args -p use_sim_time:=true for bag replay).
/**:
  ros__parameters:
    autostart: true
    # names of the 7 arm joints in human/joint_states, in the model's chain order
    joint_names: ['shoulder_flexion', 'shoulder_abduction', 'shoulder_rotation', 'elbow_flexion', 'forearm_pronation', 'wrist_flexion', 'wrist_deviation']
    # shoulder to elbow [m] (range [0.05, 0.8])
    upper_arm_length: 0.3
    # elbow to wrist [m] (range [0.05, 0.8])
    forearm_length: 0.27
    # wrist to the hand point [m] (range [0.01, 0.4])
    hand_length: 0.08
    # hand position from human/hand_pose (true) or the arm model's kinematics (false)
    use_hand_pose: false
    # oldest usable hand pose, relative to the joint state [s] (range [0.001, 5.0])
    hand_pose_timeout: 0.1
    # calibration to load at configure and write after ComputeCalibration (empty: keep computed calibrations in memory only)
    calibration_file: ''
    # k-means clusters N (calibration points, seed: 10) (range [4, 64])
    n_clusters: 10
    # eq. 1 neighbourhood radius around each centroid [m] (range [0.001, 1.0])
    rho: 0.05
    # PC1 explained-variance fraction of the 80 % rule (range [0.5, 1.0])
    pca_threshold: 0.8
    # below pca_threshold: keep PC1, combine PC1 and PC2, or refuse (one of: first, combined, refuse)
    two_pc_rule: 'first'
    # k-means iteration cap (range [1, 10000])
    max_iterations: 100
    # random draws of the seed's initialisation (best kept) (range [1, 100])
    kmeans_restarts: 10
    # random seed of the k-means initialisation (range [0, 2147483647])
    kmeans_seed: 0
    # fewest samples within rho per cluster (range [3, 100000])
    min_cluster_samples: 30
    # least joint-velocity RMS that counts as motion [rad/s] (range [0.0, 10.0])
    min_velocity_rms: 0.02
    # m_j, M_j as the p and 100-p percentiles (0: min and max) [%] (range [0.0, 49.0])
    range_percentile: 0.0
    # command DoF: closure, velocity, orientation or radius (one of: closure, velocity, orientation, radius)
    output_mapping: 'closure'
    # fraction of the signal range mapped to -100..100 deg (orientation mapping) (range [0.1, 1.0])
    orientation_range_fraction: 0.9
    # joint velocities: JointState.velocity when filled (auto), always the message, or always the Kalman filter (one of: auto, message, kalman)
    velocity_source: 'auto'
    # Kalman filter joint angle noise [rad] (range [1e-06, 1.0])
    kalman_position_noise: 0.005
    # Kalman filter white acceleration density [rad/s^2] (range [0.001, 10000.0])
    kalman_acceleration_noise: 2.0
    # input older than this makes the command invalid [s] (range [0.01, 10.0])
    input_timeout: 0.25
    # a joint state stamped more than this ahead of the node clock is dropped; one more than this before the previous restarts the stream (a restarted source), one less is dropped [s] (range [0.001, 3600.0])
    time_jump_tolerance: 1.0
    # EKNS: joint of human/foot_joint_states holding the dorsiflexion angle (rad, positive = toes up)
    foot_joint: 'ankle_dorsiflexion'
    # EKNS: maximal dorsiflexions in the calibration (range [1, 100])
    ekns_repetitions: 10
    # compute the calibration as soon as the phase markers have closed n_clusters points (ikns) or ekns_repetitions repetitions (ekns)
    auto_compute: true
    # samples kept while collecting (range [100, 10000000])
    max_calibration_samples: 200000
