rosbag2_bagfile_information:
  compression_format: ''
  compression_mode: ''
  custom_data:
    ppf_tma.generator: ppf-tma bag track
    ppf_tma.source: bags/paper_gaussian
    ppf_tma.tracker_config: TrackerConfig(filter='ppf', particles=5000, 
      bearing_sigma_deg=1.0, process_noise=5e-05, prior_range_m=10000.0, 
      prior_range_sigma_m=3500.0, prior_velocity_sigma=2.0, init_scans=1, 
      transition_weighting=False, init_sampling='gaussian', 
      prediction_sampling='gaussian', estimate='mean', likelihood='gaussian', 
      likelihood_nu=3.0, huber_c=1.345, vb_iterations=10, regularise=False, 
      gate_sigma=0.0, gate_max_consecutive=3, gate_guard='restart', 
      ukf_alpha=1.0, ukf_beta=2.0, ukf_kappa=0.0, rpekf_components=10, 
      rpekf_range_min_m=0.0, rpekf_range_max_m=0.0, mle_window_s=7200.0, 
      mle_window_scans=600, mle_restarts=2, mle_iterations=10, 
      imm_coordinates='cartesian', imm_quiet_noise=0.0, 
      imm_manoeuvre_noise=0.001, imm_quiet_sojourn_s=3600.0, 
      imm_manoeuvre_sojourn_s=300.0, imm_leg_on=0.35, imm_leg_off=0.15, 
      ambiguity_threshold=9.0, ambiguity_min_turn_deg=5.0, mle_restart_s=30.0, 
      mle_covariance='sandwich', mle_fold_noise=1e-09, leg_threshold=0.0, 
      leg_min_scans=3, leg_test_s=30.0, leg_search_s=1800.0, max_odom_age=2.0, 
      odom_wait_s=0.5, max_held_bearings=1000, odom_buffer_s=120.0, 
      contact_timeout=300.0, max_contacts=64, confirm_scans=3, 
      max_contact_id_bytes=256, max_odom_position_m=100000000.0, 
      max_odom_speed_mps=100.0, reset_on_time_jump=True, 
      time_jump_threshold_s=1.0, time_jump_confirm=3, memory_budget_mb=2048, 
      seed=0)
  duration:
    nanoseconds: 1920000000000
  files:
  - duration:
      nanoseconds: 1920000000000
    message_count: 148
    path: paper_gaussian_track.mcap
    starting_time:
      nanoseconds_since_epoch: 1000000000000000000
  message_count: 148
  relative_file_paths:
  - paper_gaussian_track.mcap
  ros_distro: rosbags
  starting_time:
    nanoseconds_since_epoch: 1000000000000000000
  storage_identifier: mcap
  topics_with_message_count:
  - message_count: 49
    topic_metadata:
      name: /track/estimate
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 50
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
      type: ppf_tma_msgs/msg/TrackEstimate
      type_description_hash: 
        RIHS01_832c2ea5143eb402fd894472e5544a23980e5f33b97cb00f271dbda38b40239d
  - message_count: 49
    topic_metadata:
      name: /track/odom
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 50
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
  - message_count: 50
    topic_metadata:
      name: /track/markers
      offered_qos_profiles:
      - avoid_ros_namespace_conventions: false
        deadline:
          nsec: 854775807
          sec: 9223372036
        depth: 50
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
      type: visualization_msgs/msg/MarkerArray
      type_description_hash: 
        RIHS01_86cb8800b6fb05b5eff1abd7a56f62a5641d3ae9a1c29e78e67e704f1d067dcf
  version: 9
