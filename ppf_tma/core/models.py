"""Motion and measurement models of bearings-only TMA (paper Section 2).

The state is the *relative* state ``x = target - ownship = [x, vx, y, vy]`` in metres and m/s,
``x`` east and ``y`` north.  Bearings are nautical: clockwise from true north,
``h(x) = atan2(x, y)`` (eq. 4).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from ppf_tma.core.arrays import FloatArray
from ppf_tma.core.contaminated import Contaminated
from ppf_tma.core.noise import Gaussian, NoiseModel, StudentT

KNOT_MPS = 1852.0 / 3600.0
"""One knot in metres per second."""

STATE_DIM = 4
"""Dimension of the state ``[x, vx, y, vy]``."""

TRUE_NORTH = 0
"""Bearing reference: clockwise from true north (``ppf_tma_msgs/Bearing.TRUE_NORTH``)."""
RELATIVE = 1
"""Bearing reference: clockwise from the ownship's bow (``ppf_tma_msgs/Bearing.RELATIVE``)."""
CONICAL = 2
"""Bearing reference: a towed line array's cone angle from its forward axis, in ``[0, pi]``,
the same for a contact to port and its mirror to starboard (``ppf_tma_msgs/Bearing.CONICAL``;
:mod:`ppf_tma.core.conical`)."""
BEARING_REFERENCES: tuple[int, ...] = (TRUE_NORTH, RELATIVE, CONICAL)
"""The reference codes a bearing may carry."""

GAUSSIAN_NOISE = "gaussian"
"""A simulated bearing noise: Gaussian."""
STUDENT_T_NOISE = "student-t"
"""A simulated bearing noise: Student-t with ``nu`` degrees of freedom."""
CONTAMINATED_NOISE = "contaminated"
"""A simulated bearing noise: Gaussian, a fraction ``outlier_fraction`` of the bearings
spurious and uniform on the circle."""
BEARING_NOISES: tuple[str, ...] = (GAUSSIAN_NOISE, STUDENT_T_NOISE, CONTAMINATED_NOISE)
"""The names of the simulated bearing noises (:meth:`BearingNoise.named`,
:attr:`BearingNoise.kind`)."""

MAX_SEED = 2**31 - 1
"""Largest seed of a node (the ``seed`` parameters' range)."""


def wrap_angle(angle_rad: npt.ArrayLike) -> FloatArray:
    """Wrap angles to ``[-pi, pi)``.

    :param angle_rad: angles in radians, any shape.
    :returns: the wrapped angles, same shape, float64.
    """
    a = np.asarray(angle_rad, dtype=np.float64)
    return np.asarray(np.mod(a + np.pi, 2.0 * np.pi) - np.pi, dtype=np.float64)


def bearing_of(state: npt.ArrayLike) -> FloatArray:
    """Nautical bearing of a relative state, eq. (4): ``h(x) = atan2(x, y)``.

    :param state: relative states ``(..., 4)``.
    :returns: bearings ``(...)`` in radians, clockwise from north, in ``(-pi, pi]``.
    """
    s = np.asarray(state, dtype=np.float64)
    return np.arctan2(s[..., 0], s[..., 2])


def bearing_residual(
    east_m: npt.ArrayLike,
    north_m: npt.ArrayLike,
    bearing_rad: npt.ArrayLike,
    work: tuple[FloatArray, FloatArray, FloatArray] | None = None,
) -> FloatArray:
    """Wrapped residual ``wrap(z - h(x))`` in ``(-pi, pi]`` with a single ``arctan2``.

    Rotating ``(x, y)`` by the measured bearing ``z`` gives ``r sin(h - z)`` and
    ``r cos(h - z)``, so ``atan2`` of the pair is ``h - z`` already wrapped.

    :param east_m: relative east positions ``x``.
    :param north_m: relative north positions ``y`` (same shape).
    :param bearing_rad: measured bearings, broadcastable to the positions.
    :param work: three contiguous arrays of the positions' shape to compute in, the result
        in the first (the same numbers as without them, and no temporaries).
    :returns: residuals ``z - h(x)`` in radians.
    """
    x = np.asarray(east_m, dtype=np.float64)
    y = np.asarray(north_m, dtype=np.float64)
    z = np.asarray(bearing_rad, dtype=np.float64)
    sin_z, cos_z = np.sin(z), np.cos(z)
    if work is None:
        return np.arctan2(y * sin_z - x * cos_z, x * sin_z + y * cos_z)
    num, den, tmp = work
    np.multiply(y, sin_z, out=num)
    num -= np.multiply(x, cos_z, out=tmp)
    np.multiply(x, sin_z, out=den)
    den += np.multiply(y, cos_z, out=tmp)
    return np.arctan2(num, den, out=num)


def check_interval(dt_s: float) -> float:
    """Validate a sampling interval.

    :param dt_s: interval ``T = t_k - t_{k-1}`` in seconds.
    :returns: ``dt_s`` as a float.
    :raises ValueError: when the interval is not finite and positive.
    """
    dt = float(dt_s)
    if not math.isfinite(dt) or dt <= 0.0:
        raise ValueError(f"sampling interval dt_s must be finite and > 0, got {dt_s!r}")
    return dt


def transition_matrix(dt_s: float) -> FloatArray:
    """Nearly-constant-velocity transition ``F(T) = I_2 (x) [[1, T], [0, 1]]`` (eq. 3).

    :param dt_s: sampling interval ``T`` in seconds.
    :returns: the 4x4 matrix ``F``.
    """
    dt = check_interval(dt_s)
    block = np.array([[1.0, dt], [0.0, 1.0]])
    return np.asarray(np.kron(np.eye(2), block), dtype=np.float64)


def process_noise_cov(dt_s: float, q: float) -> FloatArray:
    """Process noise covariance ``Q = I_2 (x) q [[T^3/3, T^2/2], [T^2/2, T]]`` (Section 3).

    :param dt_s: sampling interval ``T`` in seconds.
    :param q: process noise intensity in m^2/s^3 (>= 0).
    :returns: the 4x4 matrix ``Q``.
    """
    dt = check_interval(dt_s)
    if not math.isfinite(q) or q < 0.0:
        raise ValueError(f"process noise q must be finite and >= 0, got {q!r}")
    block = q * np.array([[dt**3 / 3.0, dt**2 / 2.0], [dt**2 / 2.0, dt]])
    return np.asarray(np.kron(np.eye(2), block), dtype=np.float64)


def process_noise_factor(dt_s: float, q: float) -> tuple[float, float, float]:
    """Cholesky factor of one axis of ``Q``: ``[[a, 0], [b, c]]`` with ``L L^T = Q_axis``.

    The per-axis structure lets the filters draw ``v = L n`` with three multiplications
    instead of a 4x4 product.

    :param dt_s: sampling interval ``T`` in seconds.
    :param q: process noise intensity in m^2/s^3 (> 0).
    :returns: ``(a, b, c)``.
    """
    dt = check_interval(dt_s)
    if not math.isfinite(q) or q <= 0.0:
        raise ValueError(f"process noise q must be finite and > 0, got {q!r}")
    a = math.sqrt(q * dt**3 / 3.0)
    b = (q * dt**2 / 2.0) / a
    c = math.sqrt(q * dt - b * b)
    return a, b, c


def propagate_cv(state: npt.ArrayLike, dt_s: float) -> FloatArray:
    """Noise-free constant-velocity propagation ``F(T) x``, element by element.

    Written out instead of a matrix product so that each row's result is bit-identical
    whatever the number of rows (BLAS kernels change their summation with the shape).

    :param state: states ``(..., 4)``.
    :param dt_s: interval in seconds.
    :returns: ``F x`` with the same shape.
    """
    dt = check_interval(dt_s)
    out = np.array(state, dtype=np.float64)
    out[..., 0::2] += dt * out[..., 1::2]  # x += dt vx and y += dt vy
    return out


def ownship_term(
    ownship_prev: npt.ArrayLike, ownship_now: npt.ArrayLike, dt_s: float
) -> FloatArray:
    """Ownship term ``U_{k,k-1} = x^o_k - F x^o_{k-1}`` of eq. (2)-(3).

    :param ownship_prev: ownship states ``(..., 4)`` at ``t_{k-1}``.
    :param ownship_now: ownship states ``(..., 4)`` at ``t_k``.
    :param dt_s: ``t_k - t_{k-1}`` in seconds.
    :returns: ``U`` with the broadcast shape ``(..., 4)``.
    """
    return np.asarray(ownship_now, dtype=np.float64) - propagate_cv(ownship_prev, dt_s)


@dataclass(frozen=True)
class BearingNoise:
    """Measurement noise of the bearings: Gaussian or Student-t, optionally contaminated by
    spurious detections, optionally with missed scans.

    The continuous part is drawn by :meth:`sample`; the contamination (with probability
    ``outlier_fraction`` a bearing is uniform on the circle instead) by :meth:`outliers` and
    the missed scans (a scan has a bearing with probability ``detection_probability``) by
    :meth:`detections`, each from a generator of its own, so that the continuous part of a
    run is the same whatever the contamination and the detections (common random numbers).

    :param sigma_rad: standard deviation (Gaussian) or scale (Student-t), radians, > 0.
    :param nu: Student-t degrees of freedom, > 0; ``math.inf`` means Gaussian.
    :param outlier_fraction: probability that a bearing is a spurious detection, uniform on
        the circle, in ``[0, 1]``.
    :param detection_probability: probability that a scan has a bearing, in ``(0, 1]``.
    """

    sigma_rad: float
    nu: float = math.inf
    outlier_fraction: float = 0.0
    detection_probability: float = 1.0

    def __post_init__(self) -> None:
        if not math.isfinite(self.sigma_rad) or self.sigma_rad <= 0.0:
            raise ValueError(f"noise sigma_rad must be finite and > 0, got {self.sigma_rad!r}")
        if math.isnan(self.nu) or self.nu <= 0.0:
            raise ValueError(f"noise nu must be > 0 (inf for Gaussian), got {self.nu!r}")
        if not 0.0 <= self.outlier_fraction <= 1.0:
            raise ValueError(
                f"noise outlier_fraction must be in [0, 1], got {self.outlier_fraction!r}"
            )
        if not 0.0 < self.detection_probability <= 1.0:
            raise ValueError(
                "noise detection_probability must be in (0, 1], got "
                f"{self.detection_probability!r}"
            )

    @classmethod
    def named(
        cls,
        kind: str,
        sigma_rad: float,
        nu: float = math.inf,
        outlier_fraction: float = 0.0,
        detection_probability: float = 1.0,
    ) -> BearingNoise:
        """The noise of one of :data:`BEARING_NOISES`, which reads only the parameter it has:
        *nu* for ``student-t``, *outlier_fraction* for ``contaminated`` (the sim's ``noise``,
        ``nu`` and ``outlier_fraction``; ``ppf-tma run --noise``).

        :param kind: the noise's name.
        :param sigma_rad: standard deviation (Gaussian) or scale (Student-t), radians.
        :param nu: Student-t degrees of freedom (``student-t`` only).
        :param outlier_fraction: probability of a spurious bearing (``contaminated`` only).
        :param detection_probability: probability that a scan has a bearing.
        :raises ValueError: for another name.
        """
        if kind not in BEARING_NOISES:
            raise ValueError(f"noise must be one of {', '.join(BEARING_NOISES)}, got {kind!r}")
        return cls(
            sigma_rad,
            nu if kind == STUDENT_T_NOISE else math.inf,
            outlier_fraction if kind == CONTAMINATED_NOISE else 0.0,
            detection_probability,
        )

    @property
    def kind(self) -> str:
        """``gaussian``, ``student-t`` or ``contaminated`` (a Gaussian or Student-t core with
        outliers)."""
        if self.outlier_fraction > 0.0:
            return CONTAMINATED_NOISE
        return GAUSSIAN_NOISE if self.gaussian else STUDENT_T_NOISE

    def outliers(self, rng: np.random.Generator, bearing_rad: npt.ArrayLike) -> FloatArray:
        """Replace each bearing by a uniform one on ``[-pi, pi)`` with probability
        ``outlier_fraction`` (two uniforms per bearing from *rng*, always drawn).

        :param rng: the contamination's generator.
        :param bearing_rad: bearings ``(K,)``.
        :returns: the contaminated bearings.
        """
        z = np.asarray(bearing_rad, dtype=np.float64)
        if self.outlier_fraction <= 0.0:
            return z.copy()
        spurious = rng.random(z.shape) < self.outlier_fraction
        uniform = rng.uniform(-np.pi, np.pi, z.shape)
        return np.where(spurious, uniform, z)

    def detections(self, rng: np.random.Generator, scans: int) -> npt.NDArray[np.bool_]:
        """Which scans have a bearing; the first always does (it starts the track).

        :param rng: the detections' generator.
        :param scans: number of scans ``K``.
        """
        if self.detection_probability >= 1.0:
            return np.ones(scans, dtype=bool)
        detected = rng.random(scans) < self.detection_probability
        detected[0] = True
        return detected

    @property
    def gaussian(self) -> bool:
        """Whether the noise is Gaussian (``nu`` infinite)."""
        return math.isinf(self.nu)

    def sample(self, rng: np.random.Generator, size: int | tuple[int, ...]) -> FloatArray:
        """Draw noise samples ``w`` (radians).

        :param rng: the generator to draw from.
        :param size: output shape.
        :returns: samples of ``sigma * N(0, 1)`` or ``sigma * t_nu``.
        """
        if self.gaussian:
            return self.sigma_rad * rng.standard_normal(size)
        return self.sigma_rad * rng.standard_t(self.nu, size)

    @property
    def core(self) -> Gaussian | StudentT:
        """The noise model of the continuous part (:mod:`ppf_tma.core.noise`)."""
        return Gaussian() if self.gaussian else StudentT(self.nu)

    @property
    def model(self) -> NoiseModel:
        """The noise model of a present bearing: :attr:`core`, :class:`Contaminated` when
        bearings can be spurious."""
        if self.outlier_fraction <= 0.0:
            return self.core
        return Contaminated(self.nu, self.outlier_fraction)

    def fisher_information(self) -> float:
        """Fisher information of the continuous part about the mean, rad^-2.

        Gaussian: ``1 / sigma^2``; Student-t: ``(nu + 1) / ((nu + 3) sigma^2)``.
        """
        return self.core.information(self.sigma_rad)


def measure_bearings(
    relative_state: npt.ArrayLike, noise: BearingNoise, rng: np.random.Generator
) -> FloatArray:
    """Noisy bearings ``z = wrap(h(x) + w)`` of eq. (4)-(5).

    :param relative_state: true relative states ``(..., 4)``.
    :param noise: the noise model.
    :param rng: generator for the noise.
    :returns: bearings ``(...)`` in radians.
    """
    true_bearing = bearing_of(relative_state)
    return wrap_angle(true_bearing + noise.sample(rng, true_bearing.shape))
