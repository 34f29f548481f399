"""What a configuration of a study runs, read from ``results.json``: its tracker parameters
(:func:`configuration`, those that change what its filter computes), the
``config/tracker.yaml`` lines that set it (:func:`tracker_yaml`), whether it is the textbook
filter (:func:`untuned`), and the study's ``default`` (the tracker's shipped configuration)."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

from ppf_tma.core.cells import GATED_FILTERS, PARTICLE_FILTERS, CellSpec
from ppf_tma.core.noise import DEFAULT_LIKELIHOOD, LikelihoodSettings, likelihood_type
from ppf_tma.core.spelling import parse_spelling
from ppf_tma.interface.default_tracker import DEFAULT_FILTER
from ppf_tma.studies.robust_aggregate import FilterKey, Results, filter_keys

DEFAULT_LABEL = DEFAULT_FILTER
"""The label of the tracker's shipped configuration in a study (``--filters default``)."""
TRACKER_PARAMETERS: tuple[str, ...] = (
    "filter",
    "likelihood",
    "likelihood_nu",
    "gate_sigma",
    "gate_max_consecutive",
    "gate_guard",
    "vb_iterations",
    "init_scans",
    "particles",
)
"""The tracker parameters a configuration sets (names of ``config/tracker.yaml``)."""
MLE_PARAMETERS: tuple[str, ...] = tuple(
    f.name for f in dataclasses.fields(CellSpec) if f.name.startswith(("mle_", "leg_"))
)
"""The batch estimator's options, window and leg changes (``CellSpec`` fields, named as the
tracker's parameters): part of an ``mle`` configuration where the results record them."""


def configuration(results: Results, key: FilterKey) -> dict[str, Any]:
    """What a configuration runs, as tracker parameters (:data:`TRACKER_PARAMETERS`),
    keeping only those that matter for its filter (no gate for a filter that does not gate,
    no particles for a Kalman filter, no nu without a Student-t likelihood, ...).

    :param results: the study's results.
    :param key: the configuration.
    :raises KeyError: when no cell has it.
    """
    cell = next(c for c in results["cells"] if (c["filter"], int(c["particles"])) == key)
    options = cell.get("filter_options") or cell.get("resolved")
    if options is None:  # results written before the cells recorded their options
        spelling = parse_spelling(str(cell["filter"]))
        options = {
            **spelling.cell(int(cell["particles"])).filter_options(),
            "likelihood": cell.get("likelihood", spelling.likelihood),
        }
    return effective(options)


def effective(options: Mapping[str, Any]) -> dict[str, Any]:
    """The tracker parameters of *options* (a cell's ``filter_options`` or ``resolved``)
    that change what its filter computes.

    :param options: a cell's filter options.
    """
    name = str(options["filter"])
    likelihood = str(options.get("likelihood", DEFAULT_LIKELIHOOD))
    out: dict[str, Any] = {"filter": name, "likelihood": likelihood}
    model = likelihood_type(likelihood)
    defaults = LikelihoodSettings()
    for key in model.settings + (model.kalman_settings if name in GATED_FILTERS else ()):
        if key in TRACKER_PARAMETERS:  # the others (huber_c) a configuration leaves alone
            default = getattr(defaults, key)
            out[key] = type(default)(options.get(key, default))
    gate = float(options.get("gate_sigma", 0.0))
    if name in GATED_FILTERS and gate > 0:
        out["gate_sigma"] = gate
        out["gate_max_consecutive"] = int(options.get("gate_max_consecutive", 3))
        if out["gate_max_consecutive"] > 0:
            out["gate_guard"] = str(options.get("gate_guard", "restart"))
    out["init_scans"] = int(options.get("init_scans", 1))
    if name in PARTICLE_FILTERS:
        out["particles"] = int(options["particles"])
        if options.get("regularise"):
            out["regularise"] = True
    if name == "ppf":
        out["ppf_variant"] = str(options.get("ppf_variant", "default"))
    if name == "mle":  # results before issue 19 do not record them: the shipped ones then
        out.update({key: options[key] for key in MLE_PARAMETERS if key in options})
    return out


def default_key(results: Results) -> FilterKey | None:
    """The ``default`` configuration of a study (None when it did not run it).

    :param results: the study's results.
    """
    keys = [k for k in filter_keys(results) if k[0] == DEFAULT_LABEL]
    return keys[0] if keys else None


def same_configuration(results: Results, a: FilterKey, b: FilterKey) -> bool:
    """Whether two configurations run the same filter with the same settings.

    :param results: the study's results.
    :param a: one configuration.
    :param b: the other.
    """
    return configuration(results, a) == configuration(results, b)


def tracker_yaml(options: Mapping[str, Any]) -> list[str]:
    """The ``config/tracker.yaml`` lines that set a configuration (the PPF variant aside:
    it is the tracker's PPF options), every parameter of :data:`TRACKER_PARAMETERS` it has.

    :param options: :func:`configuration`'s dict.
    """
    lines = []
    for name in TRACKER_PARAMETERS:
        if name in options:
            value = options[name]
            lines.append(f"{name}: {value:g}" if isinstance(value, float) else f"{name}: {value}")
    if options.get("regularise"):  # only when set: the paper's filters leave it out
        lines.append("regularise: true")
    for name in MLE_PARAMETERS:
        if name in options:
            value = options[name]
            lines.append(f"{name}: {value:g}" if isinstance(value, float) else f"{name}: {value}")
    return lines


def untuned(results: Results, key: FilterKey) -> bool:
    """Whether a configuration is its filter as the textbook gives it: Gaussian update or
    likelihood, no gate, the prior on the first bearing.

    :param results: the study's results.
    :param key: the configuration.
    """
    options = configuration(results, key)
    return (
        likelihood_type(options["likelihood"]).gaussian
        and "gate_sigma" not in options
        and options["init_scans"] == 1
    )
