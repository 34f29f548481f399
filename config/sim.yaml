# Parameters of the ppf_tma sim node (ros2 run ppf_tma sim --ros-args --params-file ...).
# Every parameter, its range and its meaning: ppf_tma/ros/params.py (SIM_PARAMS).
sim:
  ros__parameters:
    preset: paper
    contacts: [target]           # 'id' or 'id:preset'; contact i rotated by i*contact_spread_deg
    noise: gaussian              # gaussian | student-t
    nu: 3.0                      # Student-t degrees of freedom
    sigma_deg: 0.0               # 0: the preset's (1 degree for paper)
    seed: 0
    odom_rate_hz: 1.0
    publish_clock: false
    world_frame: map
    ownship_frame: base_link
    bearing_reference: true_north  # true_north | relative
    contact_spread_deg: 40.0
    start_time_s: 0.0            # 0: wall clock at start-up
    loop_gap_s: 600.0
    time_scale: 1.0              # scenario seconds per wall second
    loop: false
    presets_file: ""
    queue_depth: 100
    start_delay_s: 0.5
    wait_for_subscribers: 0
    wait_timeout_s: 30.0
    linger_s: 1.0
