rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data: null
  duration:
    nanoseconds: 72998046875
  files:
  - duration:
      nanoseconds: 72998046875
    message_count: 2630
    path: gaze_breath_session.mcap
    starting_time:
      nanoseconds_since_epoch: 1767225600000000000
  message_count: 2630
  relative_file_paths:
  - gaze_breath_session.mcap
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 1767225600000000000
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 1
    topic_metadata:
      name: /gaze/targets
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: transient_local
        history: unknown
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: srl_interfaces/msg/GazeTargetArray
      type_description_hash: 
        RIHS01_8a35fad02dd4cd4e883c42fb74bf2084fff1c0b0bafe2427feed022ba1a910b9
  - message_count: 1167
    topic_metadata:
      name: /breath/belt
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: volatile
        history: unknown
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: srl_interfaces/msg/SampleBlock
      type_description_hash: 
        RIHS01_80e27cd027a8265125f9d9b4718bcdb6d1c178522a02c762958daa84b58fbfa7
  - message_count: 2
    topic_metadata:
      name: /srl/calibration/phase
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: volatile
        history: unknown
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: srl_interfaces/msg/CalibrationPhase
      type_description_hash: 
        RIHS01_3169fb3a7e8ab69ca8cb5ecb0c411fe3234ba8d39bdfef787038d6b4b64a55a9
  - message_count: 4
    topic_metadata:
      name: /ur/target
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: volatile
        history: unknown
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: geometry_msgs/msg/PointStamped
      type_description_hash: 
        RIHS01_4c0296af86e01e562e9e0405d138a01537247580076c58ea38d7923ac1045897
  - message_count: 1440
    topic_metadata:
      name: /gaze/ray
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: volatile
        history: unknown
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: srl_interfaces/msg/GazeRay
      type_description_hash: 
        RIHS01_72dfdad240c7424a714dd077c5d3c2c4697ebe6137015429e9064d0987a06e5e
  - message_count: 16
    topic_metadata:
      name: /subject/manoeuvre
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 0
        durability: volatile
        history: unknown
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: srl_interfaces/msg/CalibrationPhase
      type_description_hash: 
        RIHS01_3169fb3a7e8ab69ca8cb5ecb0c411fe3234ba8d39bdfef787038d6b4b64a55a9
  version: 9
