"""The tracker's configuration: the filter every contact runs and the time-alignment rules.

Each field is declared once with its default, range and description (:mod:`ppf_tma.core.settings`);
the ``tracker`` node's parameters, ``config/tracker.yaml`` and the docs/ros.md table are generated
from these declarations together with the node-only settings of
:mod:`ppf_tma.interface.params.tracker`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ppf_tma.core.ambiguity_rule import (
    DEFAULT_MIN_TURN_DEG,
    DEFAULT_THRESHOLD_NATS,
    AmbiguityConfig,
)
from ppf_tma.core.filters import (
    FILTERS,
    FilterConfig,
    IMMOptions,
    LegOptions,
    MLEOptions,
    PPFOptions,
    PriorConfig,
    RangeBankOptions,
    UKFOptions,
)
from ppf_tma.core.filters.config import (
    ESTIMATES,
    GATE_GUARD,
    GATE_GUARDS,
    GATE_MAX_CONSECUTIVE,
    HUBER_C,
    IMM_COORDINATES,
    LIKELIHOODS,
    SAMPLINGS,
    STUDENT_T_NU,
    VB_ITERATIONS,
    flat_options,
)
from ppf_tma.core.initiation import MAX_INIT_SCANS
from ppf_tma.core.manoeuvre import (
    LEG_THRESHOLD_TRACKER,
)
from ppf_tma.core.models import MAX_SEED
from ppf_tma.core.settings import check_settings, option_setting, setting


@dataclass(frozen=True)
class TrackerConfig:
    """Every setting of the tracker core (see each field's description)."""

    filter: str = setting(
        "mle",
        "Filter of every contact (default: mle with likelihood student-t and leg changes, "
        "the issue-19 study's choice; imm with huber, gate 4, init 5 next: README, Which "
        "filter).",
        choices=tuple(FILTERS),
    )
    particles: int = setting(5000, "Particles per contact.", low=1, high=10_000_000)
    bearing_sigma_deg: float = setting(
        1.0,
        "Bearing 1-sigma of the likelihood and the prior, degrees, used when a message's "
        "sigma is 0.",
        low=1e-6,
        high=90.0,
    )
    process_noise: float = setting(5e-5, "Filter process noise q, m^2/s^3.", low=1e-12, high=1e6)
    prior_range_m: float = setting(
        10_000.0, "Prior range from the first bearing, m.", low=1.0, high=1e8
    )
    prior_range_sigma_m: float = setting(
        3_500.0, "Prior range standard deviation, m.", low=1e-3, high=1e8
    )
    prior_velocity_sigma: float = setting(
        2.0,
        "Prior velocity standard deviation per axis, m/s (mean = -ownship velocity).",
        low=1e-6,
        high=1e4,
    )
    init_scans: int = setting(
        1,
        "Bearings a new contact's track is initiated from: the prior is centred on a bearing "
        "they agree on and one they reject is predicted across; nothing is published for the "
        "contact until the last of them arrives, then one estimate per bearing (1: the first "
        "bearing alone).",
        low=1,
        high=MAX_INIT_SCANS,
    )
    transition_weighting: bool = setting(
        False,
        "PPF: weight particles by the transition possibility (Algorithm 1 line 6 literally).",
    )
    init_sampling: str = setting("gaussian", "PPF prior sampling.", choices=SAMPLINGS)
    prediction_sampling: str = setting(
        "gaussian", "PPF process-noise sampling.", choices=SAMPLINGS
    )
    estimate: str = setting("mean", "PPF point estimate.", choices=ESTIMATES)
    likelihood: str = setting(
        "student-t",
        "Bearing likelihood of every filter: the particle filters' weights, the Kalman "
        "filters' robust update (student-t: variational Bayes; huber: Huber's M-estimate).",
        choices=LIKELIHOODS,
    )
    likelihood_nu: float = setting(
        STUDENT_T_NU, "Degrees of freedom of the student-t likelihood.", low=1e-3, high=1e6
    )
    huber_c: float = setting(
        HUBER_C, "Threshold of the huber likelihood, in bearing sigmas.", low=1e-3, high=1e3
    )
    vb_iterations: int = setting(
        VB_ITERATIONS,
        "Kalman filters: variational-Bayes iterations of the student-t update.",
        low=1,
        high=1000,
    )
    regularise: bool = setting(
        True,
        "Particle filters: move every resampled particle by the Liu-West shrinkage kernel "
        "(the cloud keeps its mean and covariance, its copies spread out; its covariance "
        "honest where the paper's collapses); false: the filters of the paper as written.",
    )
    gate_sigma: float = setting(
        4.0,
        "Kalman filters: innovation gate in sigmas of the predicted bearing; a bearing "
        "beyond it is predicted across like a missed detection and counted (0: no gate).",
        low=0.0,
        high=1e6,
    )
    gate_max_consecutive: int = setting(
        GATE_MAX_CONSECUTIVE,
        "Kalman filters: gated bearings in a row after which one beyond the gate that agrees "
        "with the last gated one is taken by the lock-out guard (0: never, a hard gate).",
        low=0,
        high=1_000_000,
    )
    gate_guard: str = setting(
        GATE_GUARD,
        "Kalman filters: how the lock-out guard takes that bearing: restart the contact's "
        "filter from it, or inflate the covariance onto the gate.",
        choices=GATE_GUARDS,
    )
    ukf_alpha: float = setting(1.0, "UKF sigma-point spread alpha.", low=1e-6, high=10.0)
    ukf_beta: float = setting(
        2.0, "UKF prior-knowledge weight beta (2: Gaussian).", low=0.0, high=100.0
    )
    ukf_kappa: float = setting(
        0.0, "UKF secondary spread kappa (4 + kappa > 0).", low=-3.9, high=100.0
    )
    rpekf_components: int = setting(
        10, "Range-parameterised EKF: EKFs in the bank.", low=1, high=1000
    )
    rpekf_range_min_m: float = setting(
        0.0,
        "Range-parameterised EKF: smallest range of the bank, m; 0: max(prior range - 3 "
        "sigma, 1 km).",
        low=0.0,
        high=1e8,
    )
    rpekf_range_max_m: float = setting(
        0.0,
        "Range-parameterised EKF: largest range of the bank, m; 0: prior range + 3 sigma.",
        low=0.0,
        high=1e8,
    )
    mle_window_s: float = option_setting(MLEOptions, "window_s")
    mle_window_scans: int = option_setting(MLEOptions, "window_scans")
    mle_restarts: int = option_setting(MLEOptions, "restarts")
    mle_iterations: int = option_setting(MLEOptions, "iterations")
    imm_coordinates: str = setting(
        IMMOptions.coordinates,
        "IMM: the models' state coordinates, modified polar (mp) or Cartesian.",
        choices=IMM_COORDINATES,
    )
    imm_quiet_noise: float = setting(
        IMMOptions.quiet_noise,
        "IMM: process noise q of the quiet (constant-velocity) model, m^2/s^3; 0: process_noise.",
        low=0.0,
        high=1e6,
    )
    imm_manoeuvre_noise: float = setting(
        IMMOptions.manoeuvre_noise,
        "IMM: process noise q of the manoeuvre model, m^2/s^3.",
        low=1e-12,
        high=1e6,
    )
    imm_quiet_sojourn_s: float = setting(
        IMMOptions.quiet_sojourn_s,
        "IMM: mean time a contact holds its leg (the quiet model), s.",
        low=1e-3,
        high=1e9,
    )
    imm_manoeuvre_sojourn_s: float = setting(
        IMMOptions.manoeuvre_sojourn_s,
        "IMM: mean time a manoeuvre lasts (the manoeuvre model), s.",
        low=1e-3,
        high=1e9,
    )
    imm_leg_on: float = setting(
        IMMOptions.leg_on,
        "IMM: manoeuvre-model probability at or above which a leg change is declared "
        "(the estimate's leg grows by 1); at least 0.25, above imm_leg_off.",
        low=0.25,
        high=0.999,
    )
    imm_leg_off: float = setting(
        IMMOptions.leg_off,
        "IMM: manoeuvre-model probability at or below which the leg detector re-arms "
        "(hysteresis); at most 0.24, below imm_leg_on.",
        low=0.001,
        high=0.24,
    )
    ambiguity_threshold: float = setting(
        DEFAULT_THRESHOLD_NATS,
        "Towed arrays (CONICAL bearings): log-likelihood ratio, nats, of one mirror side "
        "against the other at which a contact's left/right ambiguity is resolved and the "
        "losing side dropped (once the array has turned ambiguity_min_turn_deg; earlier "
        "when both hypotheses have become one contact on one side and one leads by 1 nat).",
        low=0.1,
        high=1e6,
    )
    ambiguity_min_turn_deg: float = setting(
        DEFAULT_MIN_TURN_DEG,
        "Towed arrays: turn of the array axis, degrees (its heading's span over the "
        "contact's bearings), before which the ambiguity is never resolved: on a straight "
        "leg both sides explain the bearings equally well.",
        low=0.5,
        high=360.0,
    )
    mle_restart_s: float = option_setting(MLEOptions, "restart_s")
    mle_restart_converged_s: float = option_setting(MLEOptions, "restart_converged_s")
    mle_covariance: str = option_setting(MLEOptions, "covariance")
    mle_fold_noise: float = option_setting(MLEOptions, "fold_noise")
    leg_threshold: float = option_setting(LegOptions, "threshold", default=LEG_THRESHOLD_TRACKER)
    leg_min_scans: int = option_setting(LegOptions, "min_scans")
    leg_test_s: float = option_setting(LegOptions, "test_s")
    leg_search_s: float = option_setting(LegOptions, "search_s")
    leg_turn_rate_deg_s: float = option_setting(LegOptions, "turn_rate_deg_s")
    leg_test_nu: float = option_setting(LegOptions, "test_nu")
    max_odom_age: float = setting(
        2.0,
        "Largest distance, s, between a bearing's stamp and the nearest ownship odometry.",
        low=0.0,
        high=3600.0,
    )
    odom_wait_s: float = setting(
        0.5,
        "Wall seconds a bearing newer than the newest odometry waits for it (0: no wait).",
        low=0.0,
        high=3600.0,
    )
    max_held_bearings: int = setting(
        1000,
        "Most bearings each of the feed's holds keeps at once: waiting for the odometry of "
        "their stamp, in the reorder window, parked while a time jump waits for agreement.",
        low=1,
        high=1_000_000,
    )
    odom_buffer_s: float = setting(120.0, "Odometry history kept, s.", low=1e-3, high=86_400.0)
    contact_timeout: float = setting(
        300.0,
        "A contact without a bearing for this long (stamp time, s) is dropped.",
        low=1e-3,
        high=1e7,
    )
    max_contacts: int = setting(64, "Most contacts tracked at once.", low=1, high=100_000)
    confirm_scans: int = setting(
        3,
        "Bearings after which a contact is confirmed; when max_contacts are tracked, a new "
        "contact replaces the stalest unconfirmed one (confirmed ones are never evicted).",
        low=1,
        high=1_000_000,
    )
    max_contact_id_bytes: int = setting(
        256,
        "Longest contact_id (and bearing header.frame_id) accepted, UTF-8 bytes.",
        low=1,
        high=65_536,
    )
    max_odom_position_m: float = setting(
        1e8,
        "Odometry with |position.x| or |position.y| above this, m, is absurd and dropped.",
        low=1.0,
        high=1e15,
    )
    max_odom_speed_mps: float = setting(
        100.0, "Odometry faster than this, m/s, is absurd and dropped.", low=1e-3, high=1e6
    )
    reset_on_time_jump: bool = setting(
        True,
        "Reset the tracker when the ROS clock or the odometry stamps jump back by more than "
        "time_jump_threshold_s (a looping replay, a restarted simulation).",
    )
    time_jump_threshold_s: float = setting(
        1.0, "Smallest backward jump, s, that counts as a time jump.", low=0.0, high=1e7
    )
    time_jump_confirm: int = setting(
        3,
        "Consecutive odometry samples that must agree on a timeline back by more than "
        "time_jump_threshold_s before the tracker resets; one they do not confirm is dropped "
        "(stray_stamp), and fewer newer samples than this lose to them (a stray stamp in the "
        "future). A ROS clock jump needs no agreement. 1: the first sample decides.",
        low=1,
        high=1000,
    )
    memory_budget_mb: int = setting(
        2048,
        "Memory, MB, for every contact's filter and the buffers the parameters size; a "
        "parameter set that cannot fit is refused, and so is a new contact past it "
        "(memory_budget).",
        low=16,
        high=1_000_000_000,
    )
    seed: int = setting(
        0,
        "Tracker seed; a contact's seed derives from it and the contact id.",
        low=0,
        high=MAX_SEED,
    )

    def __post_init__(self) -> None:
        check_settings(self)
        self.filter_config()  # the combinations the filters check (e.g. the bank's interval)

    def ambiguity_config(self) -> AmbiguityConfig:
        """When a towed array's contact resolves its left/right ambiguity."""
        return AmbiguityConfig(self.ambiguity_threshold, math.radians(self.ambiguity_min_turn_deg))

    def filter_config(self) -> FilterConfig:
        """The core :class:`FilterConfig` of every contact's filter."""
        sigma = math.radians(self.bearing_sigma_deg)
        return FilterConfig(
            particles=self.particles,
            bearing_sigma_rad=sigma,
            process_noise=self.process_noise,
            prior=PriorConfig(
                range_m=self.prior_range_m,
                range_sigma_m=self.prior_range_sigma_m,
                bearing_sigma_rad=sigma,
                velocity_sigma_mps=self.prior_velocity_sigma,
            ),
            ppf=flat_options(PPFOptions, self, ""),
            likelihood=self.likelihood,
            likelihood_nu=self.likelihood_nu,
            huber_c=self.huber_c,
            gate_sigma=self.gate_sigma,
            gate_max_consecutive=self.gate_max_consecutive,
            gate_guard=self.gate_guard,
            vb_iterations=self.vb_iterations,
            regularise=self.regularise,
            ukf=flat_options(UKFOptions, self, "ukf_"),
            range_bank=flat_options(RangeBankOptions, self, "rpekf_"),
            imm=flat_options(IMMOptions, self, "imm_"),
            mle=flat_options(MLEOptions, self, "mle_"),
            legs=flat_options(LegOptions, self, "leg_"),
        )
