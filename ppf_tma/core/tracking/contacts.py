"""Contact identity: the stable key, generator and schedule phase of a contact's filter."""

from __future__ import annotations

import hashlib

import numpy as np

from ppf_tma.core.filters import BearingFilter, make_filter
from ppf_tma.core.filters.config import FilterConfig


def contact_key(contact_id: str) -> tuple[int, ...]:
    """Stable spawn key of a contact: the id's SHA-256 as eight 32-bit words.

    :param contact_id: the contact id.
    """
    digest = hashlib.sha256(contact_id.encode("utf-8")).digest()
    return tuple(int.from_bytes(digest[i : i + 4], "little") for i in range(0, 32, 4))


def contact_rng(seed: int, contact_id: str) -> np.random.Generator:
    """The generator of a contact's filter, from the tracker seed and the contact id.

    :param seed: the tracker's seed.
    :param contact_id: the contact id.
    """
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=contact_key(contact_id)))


def contact_phase(contact_id: str) -> float:
    """The schedule phase of a contact's filter, in ``[0, 1)``
    (:attr:`~ppf_tma.core.filters.base.BearingFilter.schedule_phase`): the last word of the
    id's :func:`contact_key` over ``2**32``, so the phase depends on the id alone and the
    contacts a tracker initiates in the same second (a bench, a node's restart) spread their
    leg tests and restarts over the period instead of running them all in one second of it.

    :param contact_id: the contact id.
    """
    return contact_key(contact_id)[-1] / 2.0**32


def contact_filter(
    filter_name: str, config: FilterConfig, seed: int, contact_id: str
) -> BearingFilter:
    """A contact's filter: its generator (:func:`contact_rng`) and its schedule phase
    (:func:`contact_phase`) from the tracker seed and the id, so that every filter of the
    contact (a conical contact's two hypotheses) is made alike.

    :param filter_name: the filter's spelling.
    :param config: its configuration.
    :param seed: the tracker seed.
    :param contact_id: the contact id.
    """
    flt = make_filter(filter_name, config, contact_rng(seed, contact_id))
    flt.schedule_phase = contact_phase(contact_id)
    return flt
