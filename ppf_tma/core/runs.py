"""One simulated run of a contact: the seed tree and the truth-and-bearings simulation.

Every simulated bearing of the project comes from :func:`simulate_contacts`: the Monte Carlo
runner's runs, the ``sim`` node's contacts and ``bag record-sim``'s bags.

Seeds
-----
Run ``r`` of seed ``S`` owns ``SeedSequence(S, spawn_key=(r,))`` (which is child ``r`` of
``SeedSequence(S).spawn(R)`` for any ``R > r``).  Its children draw, in this order, the
truth's process noise, the bearing noise, the filter, the spurious detections and the missed
scans (:class:`RunSeeds`).  A run's numbers
therefore depend only on ``S`` and ``r``: not on the other runs, the batch, the chunking or
the number of workers.  The simulator publishes runs too: its contact ``i`` in loop cycle
``c`` is run ``c * n + i`` of its seed, with ``n`` contacts (see
:mod:`ppf_tma.core.simulation`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import numpy.typing as npt

from ppf_tma.core.arrays import FloatArray
from ppf_tma.core.conical import measure_cone_angles, spurious_cone_angles
from ppf_tma.core.models import BearingNoise, measure_bearings
from ppf_tma.core.scenario import Ownship, Target, with_process_noise


class RunSeeds(NamedTuple):
    """The seed sequences of one run.

    :param truth: the truth's process noise.
    :param noise: the bearing noise.
    :param filter: the filter's own random numbers.
    :param outliers: the spurious detections of a contaminated noise.
    :param detections: the missed scans.
    """

    truth: np.random.SeedSequence
    noise: np.random.SeedSequence
    filter: np.random.SeedSequence
    outliers: np.random.SeedSequence
    detections: np.random.SeedSequence


def run_seed(seed: int, run: int) -> RunSeeds:
    """The seed sequences of run *run* of seed *seed* (see the module doc).

    :param seed: the study's (or the simulator's) seed, >= 0.
    :param run: the run's index, >= 0.
    """
    if isinstance(run, bool) or not isinstance(run, int | np.integer) or run < 0:
        raise ValueError(f"run must be an integer >= 0, got {run!r}")
    return RunSeeds(*np.random.SeedSequence(seed, spawn_key=(int(run),)).spawn(5))


def run_seeds(seed: int, runs: int) -> list[RunSeeds]:
    """The seed sequences of runs ``0 .. runs - 1``.

    :param seed: the study's seed.
    :param runs: number of runs.
    """
    return [run_seed(seed, r) for r in range(runs)]


@dataclass(frozen=True)
class ContactRun:
    """The truth and the bearings of one simulated contact.

    :param times_s: scan times ``(K,)``.
    :param truth: absolute target states ``(K, 4)`` (ENU metres, m/s).
    :param ownship: ownship states ``(K, 4)`` at the scan times.
    :param bearings: noisy nautical bearings ``(K,)``, radians in ``[-pi, pi)``; a towed
        array's cone angles in ``[0, pi]`` when simulated with an array axis.
    :param detected: ``(K,)`` whether the scan has a bearing (a missed scan's bearing is
        drawn all the same, and must be ignored).
    """

    times_s: FloatArray
    truth: FloatArray
    ownship: FloatArray
    bearings: FloatArray
    detected: npt.NDArray[np.bool_]

    @property
    def relative(self) -> FloatArray:
        """True relative states ``target - ownship`` ``(K, 4)``."""
        return self.truth - self.ownship


def simulate_contact(
    ownship: Ownship,
    target: Target,
    times_s: npt.ArrayLike,
    noise: BearingNoise,
    seeds: RunSeeds,
    truth_process_noise: float = 0.0,
    axis_rad: npt.ArrayLike | None = None,
) -> ContactRun:
    """Simulate one contact seen from the ownship: its truth and its noisy bearings, the one
    run of :func:`simulate_contacts` (whose parameters these are) with the seed sequences
    *seeds*.
    """
    return simulate_contacts(
        ownship, target, times_s, noise, [seeds], truth_process_noise, axis_rad
    )[0]


def simulate_contacts(
    ownship: Ownship,
    target: Target,
    times_s: npt.ArrayLike,
    noise: BearingNoise,
    seeds: Sequence[RunSeeds],
    truth_process_noise: float = 0.0,
    axis_rad: npt.ArrayLike | None = None,
) -> list[ContactRun]:
    """Simulate runs of one contact seen from the ownship: truths and noisy bearings.

    The truth is the target's constant-velocity track, or a nearly-constant-velocity track
    with intensity *truth_process_noise* drawn from ``seeds.truth``; the bearings are
    ``wrap(h(x) + w)`` of eq. (4)-(5) with ``w`` drawn from ``seeds.noise``, then contaminated
    by spurious detections (``seeds.outliers``) and thinned by missed scans
    (``seeds.detections``) as the noise says (:class:`~ppf_tma.core.models.BearingNoise`).
    With a towed array's *axis_rad* the same noise draws make cone angles instead
    (:func:`~ppf_tma.core.conical.measure_cone_angles`: the noise in the direction cosine;
    a spurious one uniform on ``[0, pi]``).

    :param ownship: the ownship.
    :param target: the target (its state at t = 0, course and speed).
    :param times_s: scan times ``(K,)``, increasing.
    :param noise: the bearing noise.
    :param seeds: each run's seed sequences.
    :param truth_process_noise: ``q`` of the truth, m^2/s^3 (0: constant velocity).
    :param axis_rad: a towed array's axis heading at each scan ``(K,)`` (None: bearings).
    :returns: one :class:`ContactRun` per run.  Each run is computed on its own ``(K,)``
        arrays (the noise-free track once for all), so its numbers do not depend on the
        batch.
    """
    times = np.asarray(times_s, dtype=np.float64)
    track = target.state(times)
    own = ownship.state(times)
    out = []
    for run in seeds:
        truth = track
        if truth_process_noise > 0.0:
            rng = np.random.default_rng(run.truth)
            truth = with_process_noise(track, times, truth_process_noise, rng)
        noise_rng = np.random.default_rng(run.noise)
        if axis_rad is None:
            bearings = measure_bearings(truth - own, noise, noise_rng)
        else:
            bearings = measure_cone_angles(truth - own, axis_rad, noise, noise_rng)
        if noise.outlier_fraction > 0.0:
            outlier_rng = np.random.default_rng(run.outliers)
            if axis_rad is None:
                bearings = noise.outliers(outlier_rng, bearings)
            else:
                bearings = spurious_cone_angles(noise, outlier_rng, bearings)
        detected = noise.detections(np.random.default_rng(run.detections), times.shape[0])
        out.append(ContactRun(times, truth, own, bearings, detected))
    return out
