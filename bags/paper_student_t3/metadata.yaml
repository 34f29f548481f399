rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data:
    ppf_tma.generator: ppf-tma bag record-sim
    ppf_tma.sim_config: SimConfig(preset='paper', contacts=('target',), 
      noise='student-t', nu=3.0, outlier_fraction=0.05, 
      detection_probability=1.0, sigma_deg=0.0, seed=0, odom_rate_hz=1.0, 
      publish_clock=True, world_frame='map', ownship_frame='base_link', 
      bearing_reference='true_north', contact_spread_deg=40.0, 
      start_time_s=1000000000.0, loop_gap_s=600.0, time_scale=1.0, loop=False, 
      presets_file='', target_turns=())
  duration:
    nanoseconds: 1920000000000
  files:
  - duration:
      nanoseconds: 1920000000000
    message_count: 3940
    path: paper_student_t3.mcap
    starting_time:
      nanoseconds_since_epoch: 1000000000000000000
  message_count: 3940
  relative_file_paths:
  - paper_student_t3.mcap
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 1000000000000000000
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 1921
    topic_metadata:
      name: /ownship/odom
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 100
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: nav_msgs/msg/Odometry
      type_description_hash: 
        RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0
  - message_count: 49
    topic_metadata:
      name: /bearing
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 100
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: ppf_tma_msgs/msg/Bearing
      type_description_hash: 
        RIHS01_8061c80613043eb5a8093975a4a3b66d9b57eabceaea495f50adf13731e91507
  - message_count: 49
    topic_metadata:
      name: /target/truth
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 100
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: nav_msgs/msg/Odometry
      type_description_hash: 
        RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0
  - message_count: 1921
    topic_metadata:
      name: /clock
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 1
        durability: volatile
        history: keep_last
        lifespan:
          nsec: 854775807
          sec: 9223372036
        liveliness: automatic
        liveliness_lease_duration:
          nsec: 854775807
          sec: 9223372036
        reliability: reliable
      serialization_format: cdr
      type: rosgraph_msgs/msg/Clock
      type_description_hash: 
        RIHS01_692f7a66e93a3c83e71765d033b60349ba68023a8c689a79e48078bcb5c58564
  version: 9
