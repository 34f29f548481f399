"""The tracker parameters ``bag track`` takes as options over its params file
(:data:`TRACK_OVERRIDES`): the parser of :mod:`ppf_tma.bag.commands` declares them from here
and :mod:`ppf_tma.bag.track` hands them to
:func:`~ppf_tma.bag.offline.tracker_settings_from`.  Cheap to import (no rosbags)."""

from __future__ import annotations

import argparse
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from ppf_tma.argtypes import nonnegative_float, positive_float
from ppf_tma.interface.params import TRACKER_SCHEMA


def tracker_default(name: str) -> object:
    """The shipped tracker's default of a parameter (its one home: the schema)."""
    return TRACKER_SCHEMA.spec(name).default


@dataclass(frozen=True)
class TrackerOverride:
    """A tracker parameter ``bag track`` takes as an option, over the params file's value
    (its default: the params file's, else the tracker's).

    :param name: the tracker parameter (the option is ``--`` and its name with dashes).
    :param kind: the option's type.
    :param text: the help text, before the default.
    :param metavar: the option's metavar (None: argparse's).
    """

    name: str
    kind: Callable[[str], Any]
    text: str
    metavar: str | None = None

    def add_to(self, parser: argparse.ArgumentParser) -> None:
        """Add the option to *parser* (default None: not given)."""
        parser.add_argument(
            "--" + self.name.replace("_", "-"),
            type=self.kind,
            default=None,
            metavar=self.metavar,
            help=f"{self.text} (default: params file, else {tracker_default(self.name)})",
        )


TRACK_OVERRIDES: tuple[TrackerOverride, ...] = (
    TrackerOverride(
        "gate_sigma", nonnegative_float, "Kalman filters' innovation gate in sigmas, 0: off", "G"
    ),
    TrackerOverride(
        "likelihood_nu", positive_float, "degrees of freedom of the student-t likelihood"
    ),
    TrackerOverride("particles", int, "particles per contact"),
    TrackerOverride("seed", int, "tracker seed"),
    TrackerOverride("init_scans", int, "bearings each track is initiated from"),
)
"""The tracker parameters ``bag track`` takes as options, in ``--help``'s order
(:func:`ppf_tma.bag.offline.tracker_settings_from` applies them)."""
