"""The tracker's towed-array contacts: a contact whose bearings are ``CONICAL`` runs a
:class:`~ppf_tma.core.ambiguity.MirrorPair` (two filters of the tracker's configured filter,
one per mirror side) instead of one filter, and its outputs carry the mirror.

* **Kind.**  A contact is conical or not by its first bearing; a bearing of the other kind
  is dropped (``invalid``, check ``reference_mixed``): a hull array's true bearings and a
  towed array's cone angles of one contact are two contacts to this tracker.
* **Memory.**  A pair holds two filters until it resolves, then the loser's filter is
  dropped and its bytes released (``memory_budget_mb`` counts both while they live); a
  hypothesis's crossing branch at endfire (:mod:`ppf_tma.core.ambiguity`, *Endfire
  crossings*) is one more for at most
  :data:`~ppf_tma.core.ambiguity.BRANCH_SCANS` scans, not counted.
* **Outputs.**  The published estimate is the more likely side
  (:attr:`~ppf_tma.core.ambiguity.MirrorPair.leader`), ``ambiguity_resolved`` False until
  the pair resolves, ``mirror_state`` and ``mirror_covariance`` the other side's (None once
  it is dropped).  While unresolved the quality is ``QUALITY_UNOBSERVABLE`` (the side, and
  so the position, is not observable yet, whatever the covariance says) and the status says
  ``left/right ambiguous``; the estimate that resolves it says which side won.  Its
  ``measured_bearing_rad`` and the scans the quality window keeps are the leader's reading
  of the cone angles (the true bearing and widened sigma its filter was given).
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import replace

from ppf_tma.core.ambiguity import SIDE_NAMES, ConeBearing, MirrorPair, PairEstimate
from ppf_tma.core.conical import endfire_sigma
from ppf_tma.core.filters import BearingFilter
from ppf_tma.core.quality import QUALITY_UNOBSERVABLE
from ppf_tma.core.tracking.inputs import Rejection, TrackOutput
from ppf_tma.core.tracking.scans import Scan

AMBIGUOUS_STATUS = "left/right ambiguous"
"""Added to the status of an unresolved contact's estimates."""
MIXED_REFERENCE = "reference_mixed"
"""The check code of a bearing whose kind (conical or not) is not its contact's."""


def mixed_reference(contact_id: str, contact_conical: bool) -> Rejection:
    """The rejection of a bearing whose kind is not its contact's.

    :param contact_id: the contact.
    :param contact_conical: whether the contact's bearings are conical.
    """
    have, got = ("CONICAL", "TRUE_NORTH or RELATIVE")
    if not contact_conical:
        have, got = got, have
    return Rejection(
        "invalid",
        f"bearing of {contact_id!r} dropped: reference is {got}, but the contact's bearings are "
        f"{have} (a towed array's cone angles and true bearings make two contacts: give them "
        "two contact ids)",
        contact_id,
        MIXED_REFERENCE,
    )


def first_sigma(scan: Scan, default_rad: float) -> float:
    """The prior's bearing sigma of a conical contact: its first cone angle's widened
    sigma (:func:`~ppf_tma.core.conical.endfire_sigma`).

    :param scan: the first scan.
    :param default_rad: the tracker's ``bearing_sigma_deg`` in radians.
    """
    assert scan.cone_rad is not None
    return float(endfire_sigma(scan.cone_rad, scan.sigma_or(default_rad)))


def cone_bearing(scan: Scan, default_sigma_rad: float) -> ConeBearing:
    """A conical scan as its contact's pair takes it.

    :param scan: the scan (conical).
    :param default_sigma_rad: the tracker's ``bearing_sigma_deg`` in radians (a message
        without a sigma).
    """
    assert scan.cone_rad is not None
    sigma = scan.sigma_or(default_sigma_rad)
    return ConeBearing(scan.cone_rad, scan.axis_rad, scan.ownship, scan.time_s, sigma)


def step_pair(pair: MirrorPair, scan: Scan, default_sigma_rad: float) -> PairEstimate:
    """One conical scan through a contact's pair.

    :param pair: the contact's pair.
    :param scan: the scan (conical).
    :param default_sigma_rad: the tracker's ``bearing_sigma_deg`` in radians (a message
        without a sigma).
    :raises ValueError: when both hypotheses' filters refuse it.
    """
    return pair.step(cone_bearing(scan, default_sigma_rad))


def start_pair(pair: MirrorPair, scan: Scan, default_sigma_rad: float) -> PairEstimate:
    """A contact's first conical scan (initiation over one bearing).

    :param pair: the contact's new pair.
    :param scan: its first scan.
    :param default_sigma_rad: the tracker's ``bearing_sigma_deg`` in radians.
    :raises ValueError: when both filters refuse it.
    """
    return pair.initialise(cone_bearing(scan, default_sigma_rad))


def initiate_pair(
    pair: MirrorPair, scans: Sequence[Scan], default_sigma_rad: float
) -> Iterator[tuple[int, PairEstimate, bool]]:
    """Initiate a conical contact's pair from its held scans
    (:meth:`~ppf_tma.core.ambiguity.MirrorPair.initiate`).

    :param pair: the contact's new pair.
    :param scans: its held scans (conical), in stamp order.
    :param default_sigma_rad: the tracker's ``bearing_sigma_deg`` in radians.
    :returns: yields ``(w, estimate, rejected)`` per scan.
    """
    sigmas = [s.sigma_or(default_sigma_rad) for s in scans]
    return pair.initiate(
        [float(s.cone_rad) for s in scans if s.cone_rad is not None],
        [s.axis_rad for s in scans],
        [s.time_s for s in scans],
        [s.ownship for s in scans],
        sigmas,
        len(scans),
    )


def read_scan(scan: Scan, estimate: PairEstimate) -> Scan:
    """The scan as the published hypothesis read it: its true bearing and widened sigma
    (what the contact's quality window and the markers' bearing line use).

    :param scan: the conical scan.
    :param estimate: the pair's output for it.
    """
    return replace(scan, bearing_rad=estimate.bearing_rad, sigma_rad=estimate.sigma_rad)


def pair_filter(pair: MirrorPair) -> BearingFilter:
    """The filter a contact's other readers see (gated counts, particles, scans): the
    published hypothesis's.

    :param pair: the contact's pair.
    """
    return pair.leading_filter


def with_mirror(output: TrackOutput, estimate: PairEstimate) -> TrackOutput:
    """A pair's output: the published side's with the ambiguity fields (module doc).

    :param output: the output of the published hypothesis's estimate.
    :param estimate: the pair's output.
    """
    mirror_state = mirror_covariance = None
    if estimate.mirror is not None:
        assert estimate.mirror.covariance is not None
        mirror_state = estimate.mirror.state[0] + output.ownship
        mirror_covariance = estimate.mirror.covariance[0]
    status, quality = output.status, output.quality
    if not estimate.resolved and output.valid:
        status, quality = f"{status}, {AMBIGUOUS_STATUS}", QUALITY_UNOBSERVABLE
    elif estimate.just_resolved and output.valid:
        status = (
            f"{status}, ambiguity resolved: {SIDE_NAMES[estimate.side]} of the array "
            f"(log likelihood ratio {abs(estimate.log_ratio):.1f})"
        )
    return replace(
        output,
        status=status,
        quality=quality,
        ambiguity_resolved=estimate.resolved,
        mirror_state=mirror_state,
        mirror_covariance=mirror_covariance,
    )
