"""``--filters default``: the tracker node's default configuration, as a Monte Carlo cell.

The default is what a user gets who starts the ``tracker`` node without touching a parameter:
the ``config/tracker.yaml`` the package ships (read with the params-file code of
:mod:`ppf_tma.interface.params.files`, validated by the node's schema).  It is resolved into a
:class:`~ppf_tma.core.cells.CellSpec` labelled ``default`` whose filter options are the
tracker's (:data:`TRACKER_CELL_FIELDS`, the particles for a particle filter, the PPF variant
named by the tracker's PPF options); the bearing sigma, ``q`` and the prior stay the
scenario's, as for every cell.  Each cell records what it resolved to (``resolved`` in its
summary).
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

from ppf_tma.core.cells import PARTICLE_FILTERS, CellSpec
from ppf_tma.core.filters import PPF_VARIANTS, LegOptions, MLEOptions, PPFOptions
from ppf_tma.core.filters.config import flat_names
from ppf_tma.core.tracking import TrackerConfig
from ppf_tma.interface.params.files import load_params_file
from ppf_tma.interface.params.tracker import tracker_settings

DEFAULT_FILTER = "default"
"""The name of the tracker's default configuration in ``--filters``."""
TRACKER_CELL_FIELDS: tuple[str, ...] = (
    "filter",
    "likelihood",
    "likelihood_nu",
    "init_scans",
    "gate_sigma",
    "gate_max_consecutive",
    "gate_guard",
    "vb_iterations",
    "regularise",
    "ambiguity_threshold",
    "ambiguity_min_turn_deg",
    *flat_names(MLEOptions, "mle_"),
    *flat_names(LegOptions, "leg_"),
)
"""Fields a :class:`TrackerConfig` and a :class:`CellSpec` share by name, copied as they are:
``mle``'s and the leg changes' options spelled flat (every field of :class:`MLEOptions` and
:class:`LegOptions`, prefixed), and the rest by name.  A filter option added to both (e.g.
``gate_sigma``) is one more name here."""
SOURCE_ROOT = Path(__file__).resolve().parents[2]


def shipped_tracker_file() -> Path:
    """The ``tracker.yaml`` the package ships: ``<prefix>/share/ppf_tma/config/`` when
    installed, else the source tree's ``config/``.

    :raises FileNotFoundError: when neither exists.
    """
    for candidate in (
        Path(sys.prefix) / "share" / "ppf_tma" / "config" / "tracker.yaml",
        SOURCE_ROOT / "config" / "tracker.yaml",
    ):
        if candidate.is_file():
            return candidate
    raise FileNotFoundError("tracker.yaml not found in share/ppf_tma/config or config/")


def default_tracker_config(path: Path | None = None) -> TrackerConfig:
    """The tracker's configuration from its params file (the shipped one by default).

    :param path: a tracker params file, or None for :func:`shipped_tracker_file`.
    :raises ConfigError: for a bad value, naming the parameter.
    """
    config, _ = tracker_settings(load_params_file(path or shipped_tracker_file(), "tracker"))
    return config


def ppf_variant_of(options: PPFOptions) -> str:
    """The name of the PPF variant with these options.

    :param options: the tracker's PPF options.
    :raises ValueError: when no named variant has them.
    """
    for name, variant in PPF_VARIANTS.items():
        if variant == options:
            return name
    raise ValueError(f"the tracker's PPF options {options} are no named variant of {PPF_VARIANTS}")


def default_cell(config: TrackerConfig | None = None, **noise: object) -> CellSpec:
    """The ``default`` cell: the tracker's filter options in a :class:`CellSpec`.

    :param config: the tracker configuration (default: :func:`default_tracker_config`).
    :param noise: the cell's other fields (``nu``, ``outlier_fraction``,
        ``detection_probability``, ``run_offset``).
    """
    cfg = config or default_tracker_config()
    fields = {name: getattr(cfg, name) for name in TRACKER_CELL_FIELDS}
    particles = cfg.particles if cfg.filter in PARTICLE_FILTERS else 0
    variant = ppf_variant_of(cfg.filter_config().ppf)
    spec = CellSpec(particles=particles, ppf_variant=variant, alias=DEFAULT_FILTER, **fields)
    return dataclasses.replace(spec, **noise)  # type: ignore[arg-type]


def tracker_label(config: TrackerConfig) -> str:
    """The label of a tracker configuration's filter as a study's cell has it
    (:attr:`CellSpec.label`, the spelling with spaces): ``mle+student-t legs=16``,
    ``ekf+student-t gate=4`` for ``filter: ekf`` with the shipped likelihood and gate.  A
    name means one configuration in every command, so a tracker says which it runs by this
    label, not by its ``filter`` parameter alone (a bare ``ekf`` is the textbook EKF).

    :param config: the tracker's configuration.
    """
    return dataclasses.replace(default_cell(config), alias="").label
