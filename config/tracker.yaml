# Parameters of the ppf_tma tracker node (ros2 run ppf_tma tracker --ros-args --params-file ...).
# Every parameter, its range and its meaning: ppf_tma/ros/params.py (TRACKER_PARAMS).
tracker:
  ros__parameters:
    filter: ppf                  # ppf | pf
    particles: 5000              # per contact
    bearing_sigma_deg: 1.0       # used when a Bearing message has sigma = 0
    process_noise: 5.0e-5        # filter q, m^2/s^3
    prior_range_m: 10000.0
    prior_range_sigma_m: 3500.0
    prior_velocity_sigma: 2.0    # m/s per axis
    # PPF options (the defaults; 'alg1' = true, max_entropy, max_entropy, map)
    transition_weighting: false
    init_sampling: gaussian      # gaussian | max_entropy
    prediction_sampling: gaussian
    estimate: mean               # mean | map
    world_frame: map
    max_odom_age: 2.0            # s between a bearing's stamp and the nearest odometry
    odom_wait_s: 0.5             # wall s a bearing waits for odometry at its stamp
    max_held_bearings: 1000
    odom_buffer_s: 120.0
    contact_timeout: 300.0       # s of stamp time without a bearing
    max_contacts: 64
    max_published_particles: 500 # 0: no track/particles
    seed: 0
    odom_queue_depth: 50
    bearing_queue_depth: 100
    publish_queue_depth: 50
