# Parameters of the ppf_tma sim node (ros2 run ppf_tma sim --ros-args --params-file ...).
# Generated from the node's parameter schema by `ppf-tma params --write`: edit the
# schema (ppf_tma/core, ppf_tma/interface/params), not this file.
# Keyed /**: every node that loads this file gets these values, whatever its
# name and namespace (load it into sim nodes only).
/**:
  ros__parameters:
    # Scenario preset (ownship, scan times, target).
    # Read-only.
    preset: paper
    # Contacts, 'id' or 'id:preset'; contact i's target is rotated by i*contact_spread_deg.
    # Read-only.
    contacts: [target]
    # Bearing noise. One of: gaussian | student-t | contaminated.
    # Read-only.
    noise: gaussian
    # Student-t degrees of freedom.
    # Range [0.001, 1e+06]. Read-only.
    nu: 3.0
    # Contaminated noise: probability that a bearing is spurious, uniform on the circle.
    # Range [0, 1]. Read-only.
    outlier_fraction: 0.05
    # Probability that a scan has a bearing (a missed scan publishes none; the first scan always
    # has one).
    # Range [0.01, 1]. Read-only.
    detection_probability: 1.0
    # Bearing noise sigma (scale for Student-t), degrees; 0: the preset's.
    # Range [0, 179]. Read-only.
    sigma_deg: 0.0
    # Seed of every random number.
    # Range [0, 2147483647]. Read-only.
    seed: 0
    # Ownship odometry rate (scenario time), Hz.
    # Range [0.001, 1000]. Read-only.
    odom_rate_hz: 1.0
    # Publish /clock (scenario stamps).
    # Read-only.
    publish_clock: false
    # Frame of odometry and truth poses (ENU).
    # Read-only.
    world_frame: map
    # Publish ownship/fix (sensor_msgs/NavSatFix, WGS84) with each odometry sample, the world
    # frame's origin at this 'LAT, LON[, ALT]' (degrees north and east; m); empty: no fixes.
    # Read-only.
    datum: ""
    # Publish ownship/odom (false with a datum: an ownship known by its fixes only, as with a GPS
    # and no odometry).
    # Read-only.
    publish_odometry: true
    # Child frame of ownship/odom.
    # Read-only.
    ownship_frame: base_link
    # Reference of the published bearings (conical: a towed line array along the ownship's heading,
    # cone angles in [0, pi] with the noise in their cosine; sigma is the broadside one). One of:
    # true_north | relative | conical.
    # Read-only.
    bearing_reference: true_north
    # Rotation between consecutive contacts' targets, degrees.
    # Range [-360, 360]. Read-only.
    contact_spread_deg: 40.0
    # Stamp of scenario time 0, s; 0: the wall clock at start-up (whole seconds) in the node, 1e9 s
    # offline (bags).
    # Range [0, 1e+11]. Read-only.
    start_time_s: 0.0
    # Scenario seconds between two loop cycles (more than the tracker's contact_timeout makes it
    # drop the old tracks).
    # Range [0.001, 1e+07]. Read-only.
    loop_gap_s: 600.0
    # Scenario seconds per wall second (changeable at run time).
    # Range [0.001, 10000].
    time_scale: 1.0
    # Restart the scenario at its end instead of exiting.
    # Read-only.
    loop: false
    # Preset TOML file; empty: the package's.
    # Read-only.
    presets_file: ""
    # Ownship path: the preset's, or (advised) the preset's until advise_at_s, then the best leg of
    # the leg advice (the tracker's ~/advise_leg, or the sim's own; docs/ros.md#leg-advice). One
    # of: preset | advised.
    # Read-only.
    ownship_mode: preset
    # Scenario time the advised ownship asks for its leg and starts it, s (ownship_mode advised;
    # within the preset's scans).
    # Range [0, 1e+07]. Read-only.
    advise_at_s: 600.0
    # Horizon of the advised legs, s; 0: to the preset's last scan.
    # Range [0, 1e+07]. Read-only.
    advise_horizon_s: 0.0
    # Turn rate of the advised legs, deg/s.
    # Range [0.001, 30]. Read-only.
    advise_turn_rate_deg_s: 0.5
    # Courses of the advised legs' grid (0, 360/n, ... degrees).
    # Range [1, 360]. Read-only.
    advise_courses: 12
    # Turns of every contact's target instead of its preset's: flat start_s, end_s, rate_deg_s
    # triples in time order (s, s, deg/s; positive = starboard), e.g. [2400.0, 2520.0, 0.5]; empty:
    # the presets' own turns.
    # Range [-1e+07, 1e+07]. Read-only.
    target_turns: []
    # Queue depth of the publications.
    # Range [1, 100000]. Read-only.
    queue_depth: 100
    # Wall seconds to wait before the first message (after wait_for_subscribers: a best-effort
    # subscriber drops what comes before it has matched the sim's writers).
    # Range [0, 3600]. Read-only.
    start_delay_s: 2.0
    # Wait (up to wait_timeout_s) until the bearing topic has this many subscribers.
    # Range [0, 1000]. Read-only.
    wait_for_subscribers: 0
    # Longest wait for subscribers, wall s.
    # Range [0, 3600]. Read-only.
    wait_timeout_s: 30.0
    # Wall seconds to keep running after the last message.
    # Range [0, 3600]. Read-only.
    linger_s: 1.0
    # ownship_mode advised: the tracker's leg-advice service to ask (ppf_tma_msgs/srv/AdviseLeg;
    # relative names are in the sim's namespace); empty: the sim advises itself (the shipped
    # tracker on its own bearings).
    # Read-only.
    advice_service: tracker/advise_leg
    # ownship_mode advised: wall seconds between publishing advise_at_s's bearings and asking the
    # service (the tracker takes them first).
    # Range [0, 60]. Read-only.
    advice_wait_s: 0.5
    # ownship_mode advised: longest wait for the service's answer, wall s; without one the sim
    # advises itself (with a warning).
    # Range [0.1, 3600]. Read-only.
    advice_timeout_s: 10.0
