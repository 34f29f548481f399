"""Frozen configuration of the filters (paper Section 5 defaults)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import TYPE_CHECKING, TypeVar

from ppf_tma.core.filters.sampling import SAMPLINGS_BY_NAME, Sampling
from ppf_tma.core.manoeuvre import LegOptions
from ppf_tma.core.noise import (
    DEFAULT_LIKELIHOOD,
    HUBER_C,
    LIKELIHOOD_MODELS,
    STUDENT_T_NU,
    VB_ITERATIONS,
    LikelihoodModel,
    LikelihoodSettings,
    likelihood_model,
    likelihood_type,
)
from ppf_tma.core.settings import (
    require_finite,
    require_integer,
    require_non_negative,
    require_positive,
    setting,
)

if TYPE_CHECKING:
    from _typeshed import DataclassInstance

SAMPLINGS: tuple[str, ...] = tuple(SAMPLINGS_BY_NAME)
"""The samplings' names (:data:`~ppf_tma.core.filters.sampling.SAMPLINGS_BY_NAME`): the choices
of ``init_sampling`` and ``prediction_sampling``."""


@dataclass(frozen=True)
class PointEstimate:
    """A PPF's point estimate: the mean under the water-poured probabilities ``P*({w})``, or
    the particle of largest weight (the MAP, Alg. 1 lines 9-10).

    :param name: its name (``PPFOptions.estimate``).
    :param is_mean: the mean (else the MAP particle).
    """

    name: str
    is_mean: bool


ESTIMATES_BY_NAME: dict[str, PointEstimate] = {
    e.name: e for e in (PointEstimate("map", is_mean=False), PointEstimate("mean", is_mean=True))
}
"""The PPF's point estimates by name (``PPFOptions.estimate``)."""
ESTIMATES: tuple[str, ...] = tuple(ESTIMATES_BY_NAME)
"""Their names: the choices of the ``estimate`` parameter."""
_Options = TypeVar("_Options", bound="DataclassInstance")
LIKELIHOODS: tuple[str, ...] = tuple(LIKELIHOOD_MODELS)
"""The likelihoods' names (:data:`~ppf_tma.core.noise.LIKELIHOOD_MODELS`): the choices of the
``likelihood`` parameter and of a cell's ``+likelihood``."""
GATE_GUARDS: tuple[str, ...] = ("inflate", "restart")
GATE_GUARD = "restart"
"""The Kalman filters' lock-out guard (one of :data:`GATE_GUARDS`)."""
GATE_MAX_CONSECUTIVE = 3
"""Gated scans in a row after which the Kalman filters take the next bearing (the guard)."""


@dataclass(frozen=True)
class PriorConfig:
    """Initialisation from the first bearing (Section 5, eq. 13).

    :param range_m: prior range ``R̄`` (10 km).
    :param range_sigma_m: prior range standard deviation ``sigma_R`` (3.5 km).
    :param bearing_sigma_rad: bearing standard deviation of the prior ``sigma`` (1 degree).
    :param velocity_sigma_mps: prior standard deviation of each velocity component (2 m/s).
    """

    range_m: float = 10_000.0
    range_sigma_m: float = 3_500.0
    bearing_sigma_rad: float = math.radians(1.0)
    velocity_sigma_mps: float = 2.0

    def __post_init__(self) -> None:
        require_positive("prior range_m", self.range_m)
        require_positive("prior range_sigma_m", self.range_sigma_m)
        require_positive("prior bearing_sigma_rad", self.bearing_sigma_rad)
        require_positive("prior velocity_sigma_mps", self.velocity_sigma_mps)


@dataclass(frozen=True)
class PPFOptions:
    """Readings of Algorithm 1 that the paper leaves open.

    :param transition_weighting: multiply the weight by ``phi(x_k | x_{k-1})`` of the sampled
        process noise (Alg. 1 line 6, literal reading).  It adds ``-chi^2_4 / 2`` of noise per
        scan to the log-weights; off by default (see the report's measurements).
    :param init_sampling: draw the initial particles from the Gaussian ``N(mu, P_1)`` or from
        ``P*`` of the prior possibility (Alg. 1 line 1, literal).
    :param prediction_sampling: draw the process noise from ``N(0, Q)`` or from ``P*`` of the
        transition possibility (Alg. 1 line 5).  With ``Q`` in metres the two coincide whenever
        ``int N̄(0, Q) <= 1``.
    :param estimate: ``map`` is the particle of largest weight (Alg. 1 line 9-10); ``mean``
        is the mean under the water-poured probabilities.
    """

    transition_weighting: bool = False
    init_sampling: str = Sampling.name
    prediction_sampling: str = Sampling.name
    estimate: str = "mean"

    def __post_init__(self) -> None:
        if self.init_sampling not in SAMPLINGS:
            raise ValueError(
                f"init_sampling must be one of {SAMPLINGS}, got {self.init_sampling!r}"
            )
        if self.prediction_sampling not in SAMPLINGS:
            raise ValueError(
                f"prediction_sampling must be one of {SAMPLINGS}, got {self.prediction_sampling!r}"
            )
        if self.estimate not in ESTIMATES:
            raise ValueError(f"estimate must be one of {ESTIMATES}, got {self.estimate!r}")


PPF_VARIANTS: dict[str, PPFOptions] = {
    "default": PPFOptions(),
    "map": PPFOptions(estimate="map"),
    "transition": PPFOptions(transition_weighting=True),
    "max_entropy_init": PPFOptions(init_sampling="max_entropy"),
    "alg1": PPFOptions(
        transition_weighting=True,
        init_sampling="max_entropy",
        prediction_sampling="max_entropy",
        estimate="map",
    ),
}
"""Named PPF variants: ``default`` is the measured choice, ``alg1`` the literal Algorithm 1,
the others change one option of ``default``."""


def ppf_variant(name: str) -> PPFOptions:
    """Look up a named PPF variant.

    :param name: one of :data:`PPF_VARIANTS`.
    :raises ValueError: for an unknown name.
    """
    try:
        return PPF_VARIANTS[name]
    except KeyError:
        raise ValueError(
            f"unknown PPF variant {name!r}; choose one of {sorted(PPF_VARIANTS)}"
        ) from None


def flat_options(cls: type[_Options], source: object, prefix: str) -> _Options:
    """The options dataclass *cls* (``MLEOptions``, ``LegOptions``, ...) from the flat fields
    of *source* named *prefix* and the option's name: the one rule by which a tracker's
    parameter or a cell's field (``mle_window_s``) spells an option (``MLEOptions.window_s``).

    :param cls: the options' dataclass.
    :param source: the flat configuration (``TrackerConfig``, ``CellSpec``).
    :param prefix: the options' prefix, e.g. ``"mle_"`` (``""``: the PPF's, spelled as they are).
    """
    return cls(**{f.name: getattr(source, prefix + f.name) for f in fields(cls)})


def flat_names(cls: type[DataclassInstance], prefix: str) -> tuple[str, ...]:
    """The flat fields that spell the options dataclass *cls* by :func:`flat_options`' rule
    (``mle_window_scans``, ``mle_restarts``, ... of :class:`MLEOptions`), in its order.

    :param cls: the options' dataclass.
    :param prefix: the options' prefix, e.g. ``"mle_"``.
    """
    return tuple(prefix + f.name for f in fields(cls))


@dataclass(frozen=True)
class UKFOptions:
    """Sigma-point parameters of the unscented Kalman filter (Julier and Uhlmann's scaled
    unscented transform, as in Wan and van der Merwe).

    With ``n = 4`` the spread is ``lambda = alpha^2 (n + kappa) - n`` and the points sit at
    ``mean ± sqrt(n + lambda)`` times the columns of the covariance's Cholesky factor.  The
    defaults ``alpha = 1, beta = 2, kappa = 0`` give ``lambda = 0``: the eight outer points
    at ``± 2 sigma`` with weight 1/8 each, the central point with mean weight 0 and
    covariance weight ``beta = 2``.  Every weight is non-negative, so the predicted bearing
    variance and the cross-covariance are sums of positive terms (``kappa = 3 - n = -1``
    would make the central mean weight negative, and a small ``alpha`` such as 1e-3 shrinks
    the points onto the mean, where the bearing is almost linear and the UKF degenerates to
    an EKF with a central-difference Jacobian); ``beta = 2`` is optimal for a Gaussian prior.

    :param alpha: spread of the sigma points, > 0 (1).
    :param beta: prior-knowledge weight of the central point, >= 0 (2).
    :param kappa: secondary spread, with ``n + kappa > 0`` (0).
    """

    alpha: float = 1.0
    beta: float = 2.0
    kappa: float = 0.0

    def __post_init__(self) -> None:
        require_positive("ukf alpha", self.alpha)
        require_non_negative("ukf beta", self.beta)
        require_finite("ukf kappa", self.kappa)
        if self.kappa <= -4.0:
            raise ValueError(f"ukf kappa must be > -4 (n + kappa > 0), got {self.kappa!r}")


@dataclass(frozen=True)
class RangeBankOptions:
    """The bank of the range-parameterised EKF (Peach, IEE Proc. F 1995).

    ``0`` for a range bound means "derived from the prior": ``range_min_m`` becomes
    ``max(R̄ - 3 sigma_R, 1 km)`` and ``range_max_m`` becomes ``R̄ + 3 sigma_R`` (see
    :func:`ppf_tma.core.filters.rpekf.range_interval`).

    :param components: number of EKFs ``M`` in the bank, 1 to 1000 (10).
    :param range_min_m: smallest range of the bank in metres, >= 0 (0: derived).
    :param range_max_m: largest range of the bank in metres, >= 0 (0: derived); when both
        are given, ``range_max_m > range_min_m``.
    """

    components: int = 10
    range_min_m: float = 0.0
    range_max_m: float = 0.0

    def __post_init__(self) -> None:
        count = self.components
        if isinstance(count, bool) or not isinstance(count, int) or not 1 <= count <= 1000:
            raise ValueError(
                f"range_bank components must be an integer in [1, 1000], got {count!r}"
            )
        require_non_negative("range_bank range_min_m", self.range_min_m)
        require_non_negative("range_bank range_max_m", self.range_max_m)
        if 0.0 < self.range_max_m <= self.range_min_m:
            raise ValueError(
                f"range_bank range_max_m must be > range_min_m ({self.range_min_m!r}), "
                f"got {self.range_max_m!r}"
            )


MLE_WINDOW_SCANS = 600
"""Most scans in ``mle``'s least-squares problem (:class:`MLEOptions`)."""
MLE_WINDOW_S = 7200.0
"""Seconds of bearings in ``mle``'s least-squares problem (:class:`MLEOptions`)."""
MLE_RESTART_S = 30.0
"""Seconds between two scans with fresh starts of ``mle`` at least (:class:`MLEOptions`)."""
MLE_RESTART_CONVERGED_S = 600.0
"""Seconds between two scans with fresh starts of ``mle`` at least once the range is resolved
(:class:`MLEOptions`)."""
MLE_FOLD_NOISE = 1e-9
"""``q`` that ages ``mle``'s folded scans, m^2/s^3 (:class:`MLEOptions`)."""
MLE_COVARIANCES: tuple[str, ...] = ("sandwich", "fisher")
"""How ``mle`` computes its covariance (:class:`MLEOptions`)."""


@dataclass(frozen=True)
class MLEOptions:
    """The batch maximum-likelihood estimator ``mle`` (Levenberg-Marquardt over the bearing
    history; :mod:`ppf_tma.core.filters.mle`).

    Each field is declared with :func:`~ppf_tma.core.settings.setting`: its default, range and
    the description of the tracker's ``mle_*`` parameter that spells it
    (:func:`~ppf_tma.core.settings.option_setting`); the checks below are the core's own
    bounds (some wider than the parameter's).

    :param window_scans: most scans in the least-squares problem, 2 to 100 000
        (:data:`MLE_WINDOW_SCANS`): the safety limit of the window's memory and cost on a
        fast sonar (10 minutes at 1 Hz; at 40 s ``window_s`` binds first); older scans are
        folded into a Gaussian prior at the window's start (marginalised, linearised at the
        current estimate), so the cost of a step stays bounded on a long track.
    :param restarts: fresh starting points per scan besides the previous solution, 0 to 100
        (2): along the new bearing at the ranges of the prior's interval (the RP-EKF bank's
        :func:`~ppf_tma.core.filters.rpekf.range_interval`), the lowest cost wins.
    :param iterations: most Levenberg-Marquardt iterations of the previous solution per scan
        (a restart gets half), 1 to 10 000 (10).
    :param window_s: most seconds of bearings in the problem, >= 0 (:data:`MLE_WINDOW_S`;
        0: only ``window_scans`` limits it); the window is folded when either overflows.
    :param restart_s: seconds between two scans with fresh starts at least, >= 0
        (:data:`MLE_RESTART_S`; 0: every scan); the scans between keep the warm start only
        (a 1 Hz sonar's bearings do not move the solution out of its basin in a second).
    :param restart_converged_s: seconds between two scans with fresh starts at least once
        a run's range is resolved (its range sigma below a tenth of the range,
        :data:`~ppf_tma.core.filters.mle.RESTART_RANGE_RATIO`), >= 0
        (:data:`MLE_RESTART_CONVERGED_S`; at most ``restart_s``: ``restart_s`` always).
    :param covariance: ``sandwich`` (the M-estimate's sandwich covariance, the loss's score
        moments taken from the window's residuals: honest when the noise is not the loss's
        likelihood) or ``fisher`` (the inverse expected Fisher information of the loss's
        likelihood).
    :param fold_noise: ``q`` of the process noise that ages the scans folded out of the
        window, m^2/s^3, >= 0 (:data:`MLE_FOLD_NOISE`; 0: the filter's ``process_noise``).
        The leg changes handle a contact's manoeuvres; with the filters' ``q`` (5e-5) a 1 Hz
        track forgot its folded scans within the hour (final RMS 4.5 times the bound, 1.2
        times with 1e-7, whose position sigma was still 30 % above the full batch's: NEES
        2).
    """

    window_scans: int = setting(
        MLE_WINDOW_SCANS,
        "Batch estimator (mle): most scans in its least-squares problem (the safety limit of "
        "its memory and cost on a fast sonar); older ones are folded into a Gaussian prior.",
        low=2,
        high=100_000,
    )
    restarts: int = setting(
        2,
        "Batch estimator (mle): fresh starts per bearing along it, across the prior's range "
        "interval, besides the previous solution.",
        low=0,
        high=100,
    )
    iterations: int = setting(
        10,
        "Batch estimator (mle): most Levenberg-Marquardt iterations per bearing (a restart "
        "gets half).",
        low=1,
        high=10_000,
    )
    window_s: float = setting(
        MLE_WINDOW_S,
        "Batch estimator (mle): seconds of bearings in its least-squares problem; older ones "
        "are folded into a Gaussian prior (0: only mle_window_scans limits the window).",
        low=0.0,
        high=1e7,
    )
    restart_s: float = setting(
        MLE_RESTART_S,
        "Batch estimator (mle): seconds between two bearings with fresh starts at least "
        "(0: every bearing); the bearings between keep the previous solution only.",
        low=0.0,
        high=1e7,
    )
    restart_converged_s: float = setting(
        MLE_RESTART_CONVERGED_S,
        "Batch estimator (mle): seconds between two bearings with fresh starts at least once "
        "the solution's range sigma is below a tenth of its range (a resolved range; "
        "mle_restart_s while it is not; at most mle_restart_s: always mle_restart_s).",
        low=0.0,
        high=1e7,
    )
    covariance: str = setting(
        "sandwich",
        "Batch estimator (mle): covariance, sandwich (the robust M-estimate's, its score "
        "moments from the window's residuals: honest when the noise is not the likelihood) or "
        "fisher (the likelihood's inverse Fisher information).",
        choices=MLE_COVARIANCES,
    )
    fold_noise: float = setting(
        MLE_FOLD_NOISE,
        "Batch estimator (mle): process noise q, m^2/s^3, that ages the bearings folded out "
        "of its window (leg changes handle manoeuvres; 0: process_noise).",
        low=0.0,
        high=1e6,
    )

    def __post_init__(self) -> None:
        require_integer("mle window_scans", self.window_scans, 2, 100_000)
        require_integer("mle restarts", self.restarts, 0, 100)
        require_integer("mle iterations", self.iterations, 1, 10_000)
        require_non_negative("mle window_s", self.window_s)
        require_non_negative("mle restart_s", self.restart_s)
        require_non_negative("mle restart_converged_s", self.restart_converged_s)
        require_non_negative("mle fold_noise", self.fold_noise)
        if self.covariance not in MLE_COVARIANCES:
            raise ValueError(
                f"mle covariance must be one of {MLE_COVARIANCES}, got {self.covariance!r}"
            )


IMM_COORDINATES: tuple[str, ...] = ("mp", "cartesian")
"""The state coordinates of the IMM's models: modified polar (the ``mpekf``'s) or Cartesian
(the ``ekf``'s)."""


@dataclass(frozen=True)
class IMMOptions:
    """The interacting-multiple-model filter ``imm`` (:mod:`ppf_tma.core.filters.imm`): a
    quiet constant-velocity model and a manoeuvre model of high process noise, switching as a
    two-state Markov chain in continuous time, and the leg-change detector on the manoeuvre
    model's probability.

    :param coordinates: the models' state coordinates, one of :data:`IMM_COORDINATES`
        (``cartesian``: measured on issue 19's turning targets, docs/filters.md).
    :param quiet_noise: ``q`` of the quiet model, m^2/s^3 (0: the filter's
        ``process_noise``).
    :param manoeuvre_noise: ``q`` of the manoeuvre model, m^2/s^3, > 0 (1e-3, with the
        sojourn times below: tuned on constant-velocity and turning targets together).
    :param quiet_sojourn_s: mean time the contact holds a leg (the quiet model), s, > 0.
    :param manoeuvre_sojourn_s: mean time a manoeuvre lasts (the manoeuvre model), s, > 0.
    :param leg_on: manoeuvre probability at or above which a leg change is declared, in
        ``(0, 1)``.
    :param leg_off: manoeuvre probability at or below which the detector re-arms (hysteresis),
        in ``(0, leg_on)``.
    """

    coordinates: str = "cartesian"
    quiet_noise: float = 0.0
    manoeuvre_noise: float = 1e-3
    quiet_sojourn_s: float = 3600.0
    manoeuvre_sojourn_s: float = 300.0
    leg_on: float = 0.35
    leg_off: float = 0.15

    def __post_init__(self) -> None:
        if self.coordinates not in IMM_COORDINATES:
            raise ValueError(
                f"imm coordinates must be one of {IMM_COORDINATES}, got {self.coordinates!r}"
            )
        require_non_negative("imm quiet_noise", self.quiet_noise)
        require_positive("imm manoeuvre_noise", self.manoeuvre_noise)
        require_positive("imm quiet_sojourn_s", self.quiet_sojourn_s)
        require_positive("imm manoeuvre_sojourn_s", self.manoeuvre_sojourn_s)
        require_finite("imm leg_on", self.leg_on)
        require_finite("imm leg_off", self.leg_off)
        if not 0.0 < self.leg_on < 1.0:
            raise ValueError(f"imm leg_on must be in (0, 1), got {self.leg_on!r}")
        if not 0.0 < self.leg_off < self.leg_on:
            raise ValueError(
                f"imm leg_off must be in (0, leg_on = {self.leg_on!r}), got {self.leg_off!r}"
            )


@dataclass(frozen=True)
class FilterConfig:
    """Configuration shared by every filter (particle and Kalman).

    :param particles: number of particles ``N`` (>= 1; ignored by the Kalman filters).
    :param bearing_sigma_rad: bearing noise ``sigma`` of the likelihood (1 degree).
    :param process_noise: ``q`` of the filter's ``Q`` in m^2/s^3 (a tuning value).
    :param prior: initialisation from the first bearing.
    :param ppf: options of the PPF (ignored by the other filters).
    :param likelihood: bearing likelihood of every filter, a name of
        :data:`~ppf_tma.core.noise.LIKELIHOOD_MODELS`: ``gaussian``, ``student-t`` with
        ``likelihood_nu`` degrees of freedom and scale ``sigma``, or ``huber`` (Huber's loss
        of ``u = r / sigma``); :attr:`likelihood_model` is its object.  The particle filters
        weight with it, the batch estimator minimises its loss and the Kalman filters take
        its robust update (:mod:`~ppf_tma.core.filters.kalman_robust`).
    :param likelihood_nu: degrees of freedom of the ``student-t`` likelihood, finite > 0
        (:data:`~ppf_tma.core.noise.STUDENT_T_NU`).
    :param huber_c: threshold ``c`` of the ``huber`` likelihood in standard deviations
        (:data:`HUBER_C`).
    :param gate_sigma: innovation gate of the Kalman filters: a bearing whose normalised
        innovation ``|nu| / sqrt(S)`` exceeds it is predicted across like a missed detection
        (0: no gate; the particle filters ignore it).  See
        :mod:`~ppf_tma.core.filters.kalman_robust`.
    :param gate_max_consecutive: after this many gated scans in a row, a bearing beyond the
        gate that agrees with the last gated one is taken by the lock-out guard (0: never, a
        hard gate) (:data:`GATE_MAX_CONSECUTIVE`).
    :param gate_guard: how the guard takes that bearing: ``restart`` (the run starts again
        from it, with the prior of a first bearing; :data:`GATE_GUARD`) or ``inflate`` (the
        predicted covariance scaled to put it on the gate's edge, then the update).
    :param vb_iterations: variational-Bayes iterations of the Kalman filters' ``student-t``
        update, >= 1 (:data:`VB_ITERATIONS`).
    :param regularise: the particle filters move every resampled particle by the
        shrinkage kernel of Liu and West (2001) at the optimal Gaussian bandwidth for ``N``
        particles (Musso, Oudjane and Le Gland 2001), which keeps the cloud's mean and
        covariance and spreads its copies (:mod:`~ppf_tma.core.filters.particle_base`);
        False (the default): the filters of the paper, as written.
    :param ukf: sigma-point parameters of the ``ukf``.
    :param range_bank: the bank of the ``rpekf``.
    :param mle: options of the batch estimator ``mle``.
    :param imm: options of the interacting-multiple-model filter ``imm``.
    :param legs: detection of the contact's leg changes.
    """

    particles: int = 5000
    bearing_sigma_rad: float = math.radians(1.0)
    process_noise: float = 5e-5
    prior: PriorConfig = field(default_factory=PriorConfig)
    ppf: PPFOptions = field(default_factory=PPFOptions)
    likelihood: str = DEFAULT_LIKELIHOOD
    likelihood_nu: float = STUDENT_T_NU
    huber_c: float = HUBER_C
    gate_sigma: float = 0.0
    gate_max_consecutive: int = GATE_MAX_CONSECUTIVE
    gate_guard: str = GATE_GUARD
    vb_iterations: int = VB_ITERATIONS
    regularise: bool = False
    ukf: UKFOptions = field(default_factory=UKFOptions)
    range_bank: RangeBankOptions = field(default_factory=RangeBankOptions)
    mle: MLEOptions = field(default_factory=MLEOptions)
    imm: IMMOptions = field(default_factory=IMMOptions)
    legs: LegOptions = field(default_factory=LegOptions)

    def __post_init__(self) -> None:
        if isinstance(self.particles, bool) or not isinstance(self.particles, int):
            raise ValueError(f"particles must be an integer >= 1, got {self.particles!r}")
        if self.particles < 1:
            raise ValueError(f"particles must be an integer >= 1, got {self.particles!r}")
        require_positive("bearing_sigma_rad", self.bearing_sigma_rad)
        require_positive("process_noise", self.process_noise)
        likelihood_type(self.likelihood)
        require_positive("likelihood_nu", self.likelihood_nu)
        require_positive("huber_c", self.huber_c)
        require_non_negative("gate_sigma", self.gate_sigma)
        require_integer("gate_max_consecutive", self.gate_max_consecutive, 0)
        require_integer("vb_iterations", self.vb_iterations, 1)
        if not isinstance(self.regularise, bool):
            raise ValueError(f"regularise must be True or False, got {self.regularise!r}")
        if self.gate_guard not in GATE_GUARDS:
            raise ValueError(f"gate_guard must be one of {GATE_GUARDS}, got {self.gate_guard!r}")
        if not isinstance(self.ukf, UKFOptions):
            raise ValueError(f"ukf must be a UKFOptions, got {self.ukf!r}")
        if not isinstance(self.range_bank, RangeBankOptions):
            raise ValueError(f"range_bank must be a RangeBankOptions, got {self.range_bank!r}")
        if not isinstance(self.mle, MLEOptions):
            raise ValueError(f"mle must be an MLEOptions, got {self.mle!r}")
        if not isinstance(self.imm, IMMOptions):
            raise ValueError(f"imm must be an IMMOptions, got {self.imm!r}")
        if not isinstance(self.legs, LegOptions):
            raise ValueError(f"legs must be a LegOptions, got {self.legs!r}")

    @property
    def likelihood_model(self) -> LikelihoodModel:
        """The bearing likelihood :attr:`likelihood` names, with this configuration's numbers
        (:func:`~ppf_tma.core.noise.likelihood_model`): what every filter weighs bearings
        with."""
        settings = LikelihoodSettings(self.likelihood_nu, self.huber_c, self.vb_iterations)
        return likelihood_model(self.likelihood, settings)
