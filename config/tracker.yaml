# Parameters of the ppf_tma tracker node (ros2 run ppf_tma tracker --ros-args --params-file ...).
# Generated from the node's parameter schema by `ppf-tma params --write`: edit the
# schema (ppf_tma/core, ppf_tma/interface/params), not this file.
# Keyed /**: every node that loads this file gets these values, whatever its
# name and namespace (load it into tracker nodes only).
/**:
  ros__parameters:
    # Filter of every contact (default: mle with likelihood student-t and leg changes, the issue-19
    # study's choice; imm with huber, gate 4, init 5 next: README, Which filter). One of: ppf | pf
    # | ekf | mpekf | rpekf | ukf | imm | mle.
    filter: mle
    # Particles per contact.
    # Range [1, 10000000].
    particles: 5000
    # Bearing 1-sigma of the likelihood and the prior, degrees, used when a message's sigma is 0.
    # Range [1e-06, 90].
    bearing_sigma_deg: 1.0
    # Filter process noise q, m^2/s^3.
    # Range [1e-12, 1e+06].
    process_noise: 5.0e-05
    # Prior range from the first bearing, m.
    # Range [1, 1e+08].
    prior_range_m: 10000.0
    # Prior range standard deviation, m.
    # Range [0.001, 1e+08].
    prior_range_sigma_m: 3500.0
    # Prior velocity standard deviation per axis, m/s (mean = -ownship velocity).
    # Range [1e-06, 10000].
    prior_velocity_sigma: 2.0
    # Bearings a new contact's track is initiated from: the prior is centred on a bearing they
    # agree on and one they reject is predicted across; nothing is published for the contact until
    # the last of them arrives, then one estimate per bearing (1: the first bearing alone).
    # Range [1, 10].
    init_scans: 1
    # PPF: weight particles by the transition possibility (Algorithm 1 line 6 literally).
    transition_weighting: false
    # PPF prior sampling. One of: gaussian | max_entropy.
    init_sampling: gaussian
    # PPF process-noise sampling. One of: gaussian | max_entropy.
    prediction_sampling: gaussian
    # PPF point estimate. One of: map | mean.
    estimate: mean
    # Bearing likelihood of every filter: the particle filters' weights, the Kalman filters' robust
    # update (student-t: variational Bayes; huber: Huber's M-estimate). One of: gaussian |
    # student-t | huber.
    likelihood: student-t
    # Degrees of freedom of the student-t likelihood.
    # Range [0.001, 1e+06].
    likelihood_nu: 3.0
    # Threshold of the huber likelihood, in bearing sigmas.
    # Range [0.001, 1000].
    huber_c: 1.345
    # Kalman filters: variational-Bayes iterations of the student-t update.
    # Range [1, 1000].
    vb_iterations: 10
    # Particle filters: move every resampled particle by the Liu-West shrinkage kernel (the cloud
    # keeps its mean and covariance, its copies spread out; its covariance honest where the paper's
    # collapses); false: the filters of the paper as written.
    regularise: true
    # Kalman filters: innovation gate in sigmas of the predicted bearing; a bearing beyond it is
    # predicted across like a missed detection and counted (0: no gate).
    # Range [0, 1e+06].
    gate_sigma: 4.0
    # Kalman filters: gated bearings in a row after which one beyond the gate that agrees with the
    # last gated one is taken by the lock-out guard (0: never, a hard gate).
    # Range [0, 1000000].
    gate_max_consecutive: 3
    # Kalman filters: how the lock-out guard takes that bearing: restart the contact's filter from
    # it, or inflate the covariance onto the gate. One of: inflate | restart.
    gate_guard: restart
    # UKF sigma-point spread alpha.
    # Range [1e-06, 10].
    ukf_alpha: 1.0
    # UKF prior-knowledge weight beta (2: Gaussian).
    # Range [0, 100].
    ukf_beta: 2.0
    # UKF secondary spread kappa (4 + kappa > 0).
    # Range [-3.9, 100].
    ukf_kappa: 0.0
    # Range-parameterised EKF: EKFs in the bank.
    # Range [1, 1000].
    rpekf_components: 10
    # Range-parameterised EKF: smallest range of the bank, m; 0: max(prior range - 3 sigma, 1 km).
    # Range [0, 1e+08].
    rpekf_range_min_m: 0.0
    # Range-parameterised EKF: largest range of the bank, m; 0: prior range + 3 sigma.
    # Range [0, 1e+08].
    rpekf_range_max_m: 0.0
    # Batch estimator (mle): seconds of bearings in its least-squares problem; older ones are
    # folded into a Gaussian prior (0: only mle_window_scans limits the window).
    # Range [0, 1e+07].
    mle_window_s: 7200.0
    # Batch estimator (mle): most scans in its least-squares problem (the safety limit of its
    # memory and cost on a fast sonar); older ones are folded into a Gaussian prior.
    # Range [2, 100000].
    mle_window_scans: 600
    # Batch estimator (mle): fresh starts per bearing along it, across the prior's range interval,
    # besides the previous solution.
    # Range [0, 100].
    mle_restarts: 2
    # Batch estimator (mle): most Levenberg-Marquardt iterations per bearing (a restart gets half).
    # Range [1, 10000].
    mle_iterations: 10
    # IMM: the models' state coordinates, modified polar (mp) or Cartesian. One of: mp | cartesian.
    imm_coordinates: cartesian
    # IMM: process noise q of the quiet (constant-velocity) model, m^2/s^3; 0: process_noise.
    # Range [0, 1e+06].
    imm_quiet_noise: 0.0
    # IMM: process noise q of the manoeuvre model, m^2/s^3.
    # Range [1e-12, 1e+06].
    imm_manoeuvre_noise: 0.001
    # IMM: mean time a contact holds its leg (the quiet model), s.
    # Range [0.001, 1e+09].
    imm_quiet_sojourn_s: 3600.0
    # IMM: mean time a manoeuvre lasts (the manoeuvre model), s.
    # Range [0.001, 1e+09].
    imm_manoeuvre_sojourn_s: 300.0
    # IMM: manoeuvre-model probability at or above which a leg change is declared (the estimate's
    # leg grows by 1); at least 0.25, above imm_leg_off.
    # Range [0.25, 0.999].
    imm_leg_on: 0.35
    # IMM: manoeuvre-model probability at or below which the leg detector re-arms (hysteresis); at
    # most 0.24, below imm_leg_on.
    # Range [0.001, 0.24].
    imm_leg_off: 0.15
    # Towed arrays (CONICAL bearings): log-likelihood ratio, nats, of one mirror side against the
    # other at which a contact's left/right ambiguity is resolved and the losing side dropped (once
    # the array has turned ambiguity_min_turn_deg; earlier when both hypotheses have become one
    # contact on one side and one leads by 1 nat).
    # Range [0.1, 1e+06].
    ambiguity_threshold: 9.0
    # Towed arrays: turn of the array axis, degrees (its heading's span over the contact's
    # bearings), before which the ambiguity is never resolved: on a straight leg both sides explain
    # the bearings equally well.
    # Range [0.5, 360].
    ambiguity_min_turn_deg: 5.0
    # Batch estimator (mle): seconds between two bearings with fresh starts at least (0: every
    # bearing); the bearings between keep the previous solution only.
    # Range [0, 1e+07].
    mle_restart_s: 30.0
    # Batch estimator (mle): seconds between two bearings with fresh starts at least once the
    # solution's range sigma is below a tenth of its range (a resolved range; mle_restart_s while
    # it is not; at most mle_restart_s: always mle_restart_s).
    # Range [0, 1e+07].
    mle_restart_converged_s: 600.0
    # Batch estimator (mle): covariance, sandwich (the robust M-estimate's, its score moments from
    # the window's residuals: honest when the noise is not the likelihood) or fisher (the
    # likelihood's inverse Fisher information). One of: sandwich | fisher.
    mle_covariance: sandwich
    # Batch estimator (mle): process noise q, m^2/s^3, that ages the bearings folded out of its
    # window (leg changes handle manoeuvres; 0: process_noise).
    # Range [0, 1e+06].
    mle_fold_noise: 1.0e-09
    # Leg changes (manoeuvres): threshold of the filter's test (mle: the score statistic of a
    # velocity change over the change time, chi-square 2 at each time on a straight track, and the
    # two-leg likelihood ratio); a change above it is accepted, the estimate's leg grows by 1 (0:
    # no detection).
    # Range [0, 1e+06].
    leg_threshold: 16.0
    # Leg changes: bearings each leg has at least before a change between them is tested.
    # Range [2, 1000].
    leg_min_scans: 3
    # Leg changes: seconds between two tests at least (0: every bearing).
    # Range [0, 1e+07].
    leg_test_s: 30.0
    # Leg changes: how far back from the newest bearing a change is looked for, s (a change that
    # old would have raised an earlier test).
    # Range [1, 1e+07].
    leg_search_s: 1800.0
    # Leg changes (mle): the turn rate, deg/s, the two-leg model assumes between two legs (its arc
    # cuts the corner of the legs' lines by about |v| theta^3 / (12 rate)); 0: a change in no time,
    # the corner. Set the contacts' expected rate: 0.5 a ship's standard turn (and when unknown), 2
    # a contact known to turn fast (docs/filters.md).
    # Range [0, 10].
    leg_turn_rate_deg_s: 0.5
    # Leg changes (mle): > 0: degrees of freedom of a Student-t loss the test's score and ratio are
    # computed with (self-normalised; 10 detected a turn 1-2 scans sooner on Gaussian and
    # contaminated bearings, not on heavy-tailed ones; docs/filters.md); 0: the filter's own loss.
    # Range [0, 1e+06].
    leg_test_nu: 0.0
    # Largest distance, s, between a bearing's stamp and the nearest ownship odometry.
    # Range [0, 3600].
    max_odom_age: 2.0
    # Wall seconds a bearing newer than the newest odometry waits for it (0: no wait).
    # Range [0, 3600].
    odom_wait_s: 0.5
    # Most bearings each of the feed's holds keeps at once: waiting for the odometry of their
    # stamp, in the reorder window, parked while a time jump waits for agreement.
    # Range [1, 1000000].
    max_held_bearings: 1000
    # Odometry history kept, s.
    # Range [0.001, 86400].
    odom_buffer_s: 120.0
    # A contact without a bearing for this long (stamp time, s) is dropped.
    # Range [0.001, 1e+07].
    contact_timeout: 300.0
    # Most contacts tracked at once.
    # Range [1, 100000].
    max_contacts: 64
    # Bearings after which a contact is confirmed; when max_contacts are tracked, a new contact
    # replaces the stalest unconfirmed one (confirmed ones are never evicted).
    # Range [1, 1000000].
    confirm_scans: 3
    # Longest contact_id (and bearing header.frame_id) accepted, UTF-8 bytes.
    # Range [1, 65536].
    max_contact_id_bytes: 256
    # Odometry with |position.x| or |position.y| above this, m, is absurd and dropped.
    # Range [1, 1e+15].
    max_odom_position_m: 100000000.0
    # Odometry faster than this, m/s, is absurd and dropped.
    # Range [0.001, 1e+06].
    max_odom_speed_mps: 100.0
    # Reset the tracker when the ROS clock or the odometry stamps jump back by more than
    # time_jump_threshold_s (a looping replay, a restarted simulation).
    reset_on_time_jump: true
    # Smallest backward jump, s, that counts as a time jump.
    # Range [0, 1e+07].
    time_jump_threshold_s: 1.0
    # Consecutive odometry samples that must agree on a timeline back by more than
    # time_jump_threshold_s before the tracker resets; one they do not confirm is dropped
    # (stray_stamp), and fewer newer samples than this lose to them (a stray stamp in the future).
    # A ROS clock jump needs no agreement. 1: the first sample decides.
    # Range [1, 1000].
    time_jump_confirm: 3
    # Memory, MB, for every contact's filter and the buffers the parameters size; a parameter set
    # that cannot fit is refused, and so is a new contact past it (memory_budget).
    # Range [16, 1000000000].
    memory_budget_mb: 2048
    # Tracker seed; a contact's seed derives from it and the contact id.
    # Range [0, 2147483647].
    seed: 0
    # Frame of the odometry and of every output (ENU, REP 103); empty: the first odometry's
    # header.frame_id (e.g. odom), after which odometry in another frame is dropped as if it had
    # been set.
    world_frame: ""
    # Use odometry whatever its header.frame_id; by default odometry not in the world frame is
    # dropped (frame_mismatch) with a throttled warning.
    accept_any_odom_frame: false
    # Where the ownship's position comes from: odometry (ownship/odom), fix (ownship/fix,
    # sensor_msgs/NavSatFix: WGS84 in the local ENU frame at the datum; velocity and heading from
    # the odometry when it comes too, else from successive fixes), or auto: odometry until the
    # first fix, fixes from then on (the tracker resets once at the switch when it had odometry).
    # One of: auto | odometry | fix.
    # Read-only.
    ownship_source: auto
    # Origin of the local ENU frame on the earth, 'LAT, LON[, ALT]' (degrees north and east, WGS84;
    # m): the fixes are converted to it and the estimates' latitude and longitude (and track/fix)
    # from it; empty: the first fix (without fixes: no latitude and longitude). With odometry, the
    # world frame's origin (an ENU frame, e.g. navsat_transform's map).
    # Read-only.
    datum: ""
    # Sensors mounted away from the ownship's reference point or turned: entries
    # 'FRAME:X:Y:YAW_DEG', FRAME a bearing's header.frame_id, X forward and Y to port of the
    # odometry's child frame (m), YAW_DEG counter-clockwise from the bow (REP 103, as a static tf
    # gives it); its bearings are taken from the sensor's position, and RELATIVE ones from its
    # axis. A frame not listed is at the reference point, looking ahead.
    sensor_mounts: []
    # Velocity arrow on track/markers: the motion over this many seconds (0: no arrow).
    # Range [0, 1e+06].
    marker_velocity_horizon_s: 600.0
    # Length of the last bearing's line from the ownship on track/markers, m (0: to the estimate's
    # range).
    # Range [0, 1e+08].
    marker_bearing_length_m: 0.0
    # Recent estimates in each contact's trail on track/markers (0: no trail).
    # Range [0, 10000].
    marker_trail_length: 100
    # Size of the position sphere on track/markers, m; lines are a fifth of it wide, labels 1.5
    # times it high.
    # Range [0.001, 1e+06].
    marker_scale_m: 200.0
    # Most particles on track/particles (0: do not publish particles).
    # Range [0, 1000000].
    max_published_particles: 500
    # Also publish the particles as geometry_msgs/PoseArray on track/particle_poses (costly: one
    # Python object per particle; track/particles is a PointCloud2).
    publish_particle_poses: false
    # Bearings queued per tracked contact; when full the oldest is dropped (queue_full).
    # Range [1, 100000].
    contact_queue_depth: 10
    # Bearings queued for contacts not tracked yet, shared; when full the oldest is dropped
    # (new_contact_queue_full).
    # Range [1, 1000000].
    new_contact_queue_depth: 100
    # Most bearings per wall second accepted per contact and sensor (header.frame_id), sustained (a
    # burst of up to 5 s of it is taken, e.g. a backlog after a busy spell), the excess dropped on
    # arrival (rate_limited); 0: no limit.
    # Range [0, 1e+06].
    max_bearing_rate_hz: 20.0
    # Seconds (wall; bag time offline) a contact's bearings are held, while more than one sensor
    # (header.frame_id) reports it, so that they are applied in stamp order (a bearing goes as soon
    # as every sensor has reported past it); one arriving later than that after a bearing stamped
    # after it is dropped (stale). A contact one sensor reports is not held. 0: none.
    # Range [0, 60].
    reorder_window_s: 0.5
    # Longest wall time the filters run before the node serves its other callbacks, s.
    # Range [0.001, 10].
    work_slice_s: 0.05
    # Period of /diagnostics, wall s (0: not published).
    # Range [0, 3600]. Read-only.
    diagnostics_period_s: 1.0
    # Most contact statuses on /diagnostics, the worst levels first.
    # Range [0, 100000].
    diagnostics_max_contacts: 100
    # Diagnostics WARN: last odometry older than this, wall s.
    # Range [0, 1e+06].
    diag_odom_age_warn_s: 2.0
    # Diagnostics ERROR: last odometry older than this, wall s.
    # Range [0, 1e+06].
    diag_odom_age_error_s: 10.0
    # Diagnostics WARN: a contact's last estimate older than this, wall s.
    # Range [0, 1e+07].
    diag_estimate_age_warn_s: 120.0
    # Diagnostics ERROR: a contact's last estimate older than this, wall s.
    # Range [0, 1e+07].
    diag_estimate_age_error_s: 600.0
    # Diagnostics WARN: a contact's position sigma (sqrt of the trace) above this, m.
    # Range [0, 1e+09].
    diag_position_sigma_warn_m: 5000.0
    # Diagnostics WARN: p99 processing time per bearing above this, ms.
    # Range [0, 1e+06].
    diag_processing_warn_ms: 100.0
    # Diagnostics ERROR: p99 processing time per bearing above this, ms.
    # Range [0, 1e+06].
    diag_processing_error_ms: 1000.0
    # Diagnostics WARN: this many bearings queued or more.
    # Range [1, 10000000].
    diag_backlog_warn: 100
    # Track only the contacts of shard i of n ('i/n'): n trackers with shards 0/n .. (n-1)/n share
    # one bearing topic, each contact tracked by exactly one (stable SHA-256 hash of its id); 0/1:
    # every contact.
    # Read-only.
    shard: "0/1"
    # Queue depth of ownship/odom: the odometry DDS holds while the node is busy with a bearing (2
    # s at 1 kHz); what overflows it leaves a gap bearings cannot be placed in.
    # Range [1, 100000]. Read-only.
    odom_queue_depth: 2000
    # Queue depth of bearing.
    # Range [1, 100000]. Read-only.
    bearing_queue_depth: 100
    # Queue depth of the track/* publications.
    # Range [1, 100000]. Read-only.
    publish_queue_depth: 50
