"""Sharding contacts over tracker processes: ``shard = "i/n"`` tracks the contacts of shard i.

A contact belongs to shard ``H(id) mod n`` where ``H`` is the first 8 bytes, little endian,
of the SHA-256 of its id's UTF-8 bytes: the same on every machine, in every process and
every Python version (unlike ``hash()``, which is salted per process).  ``n`` tracker
processes with shards ``0/n`` .. ``(n-1)/n`` on one ``bearing`` topic therefore track every
contact exactly once, and each contact's estimates are those a single tracker would give
(its filter's seed depends only on the tracker seed and its id).
"""

from __future__ import annotations

import hashlib
import re
from dataclasses import dataclass

_SHARD_RE = re.compile(r"^\s*(\d+)\s*/\s*(\d+)\s*$")
MAX_SHARDS = 4096
"""Largest shard count."""


def contact_hash(contact_id: str) -> int:
    """The stable 64-bit hash of a contact id (see the module doc).

    :param contact_id: the id.
    """
    return int.from_bytes(hashlib.sha256(contact_id.encode("utf-8")).digest()[:8], "little")


@dataclass(frozen=True)
class Shard:
    """Shard ``index`` of ``count``.

    :param index: this tracker's shard, ``0 <= index < count``.
    :param count: the number of shards (tracker processes).
    """

    index: int = 0
    count: int = 1

    @classmethod
    def parse(cls, text: str) -> Shard:
        """Parse ``"i/n"``.

        :param text: e.g. ``"0/2"``.
        :raises ValueError: naming the value when it is not ``i/n`` with ``0 <= i < n``.
        """
        match = _SHARD_RE.match(text) if isinstance(text, str) else None
        if match is None:
            raise ValueError(f"shard must be 'i/n' (e.g. '0/2'), got {text!r}")
        index, count = int(match[1]), int(match[2])
        if not 1 <= count <= MAX_SHARDS or not 0 <= index < count:
            raise ValueError(f"shard must be 'i/n' with 0 <= i < n <= {MAX_SHARDS}, got {text!r}")
        return cls(index, count)

    def owns(self, contact_id: str) -> bool:
        """Whether this shard tracks *contact_id*.

        :param contact_id: the contact.
        """
        return self.count == 1 or contact_hash(contact_id) % self.count == self.index

    def __str__(self) -> str:
        return f"{self.index}/{self.count}"


EVERY_CONTACT = Shard()
"""The one shard of an unsharded tracker (``0/1``)."""
