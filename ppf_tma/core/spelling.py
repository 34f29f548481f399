"""Filter spellings: one filter configuration as one word of a command line.

A spelling is ``FILTER[+LIKELIHOOD][:KEY=VALUE]...`` — ``ekf``, ``ppf+student-t``,
``ukf+student-t:gate=4:init=5``, ``rpekf:gate=3:guard=inflate:5``, ``ppf[alg1]`` — so that a
study can run each filter tuned as a TMA engineer would, beside the others.  The keys
(:data:`SPELLING_KEYS`) set :class:`~ppf_tma.core.cells.CellSpec` fields:

* ``gate=G``: the Kalman filters' innovation gate in sigmas (``gate_sigma``; 0: off);
* ``guard=off``, ``guard=HOW`` or ``guard=HOW:K``: the gate's lock-out guard (``gate_guard``,
  one of :data:`~ppf_tma.core.filters.config.GATE_GUARDS`, after ``K`` gated bearings in a
  row, ``gate_max_consecutive``; ``off``: a hard gate);
* ``init=M``: initiate the track from its first ``M`` bearings (``init_scans``);
* ``reg=on`` (or ``off``): the particle filters' shrinkage kernel after each resampling
  (``regularise``; :meth:`~ppf_tma.core.filters.particle_base.ParticleFilterBase._regularise`);
* ``lr=L`` and ``turn=D``: a towed array's resolution rule, the log likelihood ratio
  (``ambiguity_threshold``, nats) and the axis turn (``ambiguity_min_turn_deg``, degrees)
  that resolve the left/right ambiguity (:mod:`ppf_tma.core.ambiguity_rule`; cells with
  ``bearings`` conical);
* ``legs=H``: detect the contact's leg changes, threshold ``H`` (``leg_threshold``; 0: off;
  :mod:`~ppf_tma.core.manoeuvre`);
* ``legrate=R``: the turn rate, deg/s, ``mle``'s two-leg model assumes between two legs
  (``leg_turn_rate_deg_s``, 0 to 10; 0: the corner, a change in no time);
* ``legnu=NU``: the degrees of freedom of the Student-t loss ``mle``'s leg-change test is
  computed with (``leg_test_nu``; 0: the filter's own loss);
* ``window=S``: ``mle``'s window in seconds (``mle_window_s``);

and ``ppf[VARIANT]`` names a PPF variant (``ppf_variant``).  An option given in the spelling
wins over the command's options (``--gate-sigma``, ``--init-scans``, ``--ppf-variant``, ...):
the cell has that value only, where the command's lists would give one cell per value.

A cell's label (:attr:`CellSpec.label`) is its spelling with spaces for the colons between
options: ``ukf+student-t gate=4 init=5`` is ``ukf+student-t:gate=4:init=5``
(:func:`spelling_of` and :func:`parse_spelling` are inverses on the canonical spelling).
This module is the one parser of that grammar: every command that takes a filter uses it.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

from ppf_tma.core.cells import GATED_FILTERS, PARTICLE_FILTERS, CellSpec
from ppf_tma.core.filters import FILTERS, PPF_VARIANTS
from ppf_tma.core.filters.config import GATE_GUARDS, GATE_MAX_CONSECUTIVE, LIKELIHOODS
from ppf_tma.core.initiation import MAX_INIT_SCANS
from ppf_tma.core.manoeuvre import MAX_LEG_TEST_NU, MAX_LEG_TURN_RATE_DEG_S
from ppf_tma.core.noise import DEFAULT_LIKELIHOOD, likelihood_type

SPELLING_KEYS: tuple[str, ...] = (
    "gate",
    "guard",
    "init",
    "lr",
    "turn",
    "legs",
    "legrate",
    "legnu",
    "window",
    "reg",
)
"""The option keys of a spelling, in the order of a label."""
KEY_FIELDS: dict[str, tuple[str, ...]] = {
    "gate": ("gate_sigma",),
    "guard": ("gate_guard", "gate_max_consecutive"),
    "init": ("init_scans",),
    "reg": ("regularise",),
    "lr": ("ambiguity_threshold",),
    "turn": ("ambiguity_min_turn_deg",),
    "legs": ("leg_threshold",),
    "legrate": ("leg_turn_rate_deg_s",),
    "legnu": ("leg_test_nu",),
    "window": ("mle_window_s",),
}
"""The :class:`CellSpec` fields each key sets."""
NUMBER_KEYS: dict[str, tuple[Callable[[float], bool], str]] = {
    "gate": (lambda x: x >= 0, "a finite number >= 0 (sigmas; 0: off)"),
    "legs": (lambda x: x >= 0, "a finite number >= 0 (threshold; 0: off)"),
    "window": (lambda x: x >= 0, "a finite number >= 0 (seconds; 0: no limit)"),
    "legrate": (
        lambda x: 0.0 <= x <= MAX_LEG_TURN_RATE_DEG_S,
        f"a number in [0, {MAX_LEG_TURN_RATE_DEG_S:g}] (deg/s; 0: a corner)",
    ),
    "legnu": (
        lambda x: 0.0 <= x <= MAX_LEG_TEST_NU,
        f"a number in [0, {MAX_LEG_TEST_NU:g}] (degrees of freedom; 0: the filter's loss)",
    ),
    "lr": (lambda x: x > 0, "a finite number > 0"),
    "turn": (lambda x: x > 0, "a finite number > 0"),
}
"""The keys whose value is one finite number: what it must be, and how the error says so."""
SPELLED_FIELDS: tuple[str, ...] = tuple(f for key in SPELLING_KEYS for f in KEY_FIELDS[key])
"""Every :class:`CellSpec` field a spelling sets (with its likelihood and filter): what a
spelling that does not give one means by it is the field's default."""
GATE_KEYS = frozenset({"gate", "guard"})
"""Keys that only the gated (Kalman) filters take."""
MLE_KEYS = frozenset({"window", "legrate", "legnu"})
"""Keys that only the batch estimator ``mle`` takes."""
PARTICLE_KEYS = frozenset({"reg"})
"""Keys that only the particle filters take."""
SPELLING_HELP = (
    "add :gate=G (Kalman filters' innovation gate, sigmas), :guard=off|restart|inflate[:K] "
    f"(its lock-out guard), :init=M (initiate from the first M bearings, 1..{MAX_INIT_SCANS}), "
    ":lr=L and :turn=D (towed arrays: the log likelihood ratio and the axis turn, degrees, "
    "that resolve the left/right ambiguity), :legs=H (detect leg changes, threshold H; 0: "
    "off), :legrate=R (mle: the turn rate between legs, deg/s, 0..10; 0: a corner), "
    ":legnu=NU (mle: the Student-t nu of the leg-change test's loss; 0: the filter's), "
    ":window=S (mle's window, seconds), :reg=on (particle filters: a shrinkage kernel "
    "after each resampling) to tune one filter, e.g. "
    "ukf+student-t:gate=4:init=5, mle+student-t:legs=16; options in a filter's spelling win "
    "over --gate-sigma and --init-scans"
)
"""What the ``--filter``/``--filters`` help says about the options."""


@dataclass(frozen=True)
class Spelling:
    """A parsed spelling: the filter, its likelihood and the options it gave.

    :param filter: a filter name of :data:`~ppf_tma.core.filters.FILTERS`.
    :param likelihood: its likelihood (``gaussian`` when not spelled).
    :param settings: the :class:`CellSpec` fields the spelling set, as ``(field, value)``
        pairs (``ppf_variant``, ``gate_sigma``, ``gate_guard``, ``gate_max_consecutive``,
        ``init_scans``).
    """

    filter: str
    likelihood: str = DEFAULT_LIKELIHOOD
    settings: tuple[tuple[str, Any], ...] = ()

    @property
    def fields(self) -> dict[str, Any]:
        """The fields the spelling set."""
        return dict(self.settings)

    def values(self, field: str, command: Sequence[Any]) -> tuple[Any, ...]:
        """The values of *field* to make cells for: the spelling's when it set it, else the
        command's (one cell each).

        :param field: a :class:`CellSpec` field, e.g. ``gate_sigma``.
        :param command: the command's values of it.
        """
        fields = self.fields
        return (fields[field],) if field in fields else tuple(command)

    def cell(self, particles: int, **fields: Any) -> CellSpec:
        """The cell of this spelling: *fields* (the command's), overridden by the spelling's.

        :param particles: particles (used by the particle filters only; 0 for the others).
        :param fields: other :class:`CellSpec` fields (the noise, the command's settings).
        """
        values = {**fields, **self.fields}
        count = particles if self.filter in PARTICLE_FILTERS else 0
        return CellSpec(self.filter, count, likelihood=self.likelihood, **values)


def parse_spelling(text: str, others: Sequence[str] = ()) -> Spelling:
    """Parse ``FILTER[+LIKELIHOOD][:KEY=VALUE]...``.

    A label (``ukf+student-t gate=4 init=5``: spaces for the colons) is read the same way.

    :param text: the spelling.
    :param others: names the caller accepts besides the filters (e.g. ``default``), for the
        message about an unknown filter.
    :raises ValueError: naming the spelling and the bad part (filter, likelihood, key, value).
    """
    head, *parts = ":".join(text.split()).split(":")
    name, plus, likelihood = head.partition("+")
    settings: dict[str, Any] = {}
    name = _filter_name(text, name, settings, others)
    if plus and not likelihood:
        raise ValueError(
            f"filter {text!r}: name a likelihood after '+' ({', '.join(LIKELIHOODS)})"
        )
    if likelihood:
        try:
            likelihood_type(likelihood)
        except ValueError as error:
            raise ValueError(f"filter {text!r}: {error}") from None
    seen: set[str] = set()
    for key, value in _options(text, parts):
        if key not in SPELLING_KEYS:
            raise ValueError(
                f"filter {text!r}: unknown option {key!r}; options are "
                f"{', '.join(f'{k}=' for k in SPELLING_KEYS)}"
            )
        if key in seen:
            raise ValueError(f"filter {text!r}: option {key!r} given twice")
        seen.add(key)
        if key in GATE_KEYS and name not in GATED_FILTERS:
            raise ValueError(
                f"filter {text!r}: {key}= applies to the gated Kalman filters "
                f"({', '.join(GATED_FILTERS)}), not {name}"
            )
        if key in MLE_KEYS and name != "mle":
            raise ValueError(f"filter {text!r}: {key}= applies to mle, not {name}")
        if key in PARTICLE_KEYS and name not in PARTICLE_FILTERS:
            raise ValueError(
                f"filter {text!r}: {key}= applies to the particle filters "
                f"({', '.join(PARTICLE_FILTERS)}), not {name}"
            )
        settings.update(_value(text, key, value))
    spelling = Spelling(name, likelihood or DEFAULT_LIKELIHOOD, tuple(settings.items()))
    spelling.cell(1)  # every other check of the cell's settings
    return spelling


def spelling_of(spec: CellSpec) -> str:
    """The canonical spelling of a cell's filter: its label (without an alias) with colons.

    :param spec: the cell.
    """
    plain = dataclasses.replace(spec, alias="") if spec.alias else spec
    base = plain.label.split(" ")[0]
    return base + "".join(f":{name}={value}" for name, value in plain.label_options())


def label_of(text: str) -> str:
    """The label of the cells of a spelling (its options at their spelled values).

    :param text: a spelling.
    """
    return parse_spelling(text).cell(1).label


def _filter_name(text: str, name: str, settings: dict[str, Any], others: Sequence[str]) -> str:
    """The filter of ``name`` or ``ppf[VARIANT]`` (the variant goes into *settings*)."""
    if name.endswith("]") and "[" in name:
        name, _, variant = name[:-1].partition("[")
        if name != "ppf":
            raise ValueError(f"filter {text!r}: only ppf has variants ([...]), not {name}")
        if variant not in PPF_VARIANTS:
            raise ValueError(
                f"filter {text!r}: PPF variant must be one of {', '.join(PPF_VARIANTS)}, "
                f"got {variant!r}"
            )
        settings["ppf_variant"] = variant
    if name not in FILTERS:
        names = ", ".join([*FILTERS, *(f"or {other}" for other in others)])
        raise ValueError(f"filter {text!r}: filter must be one of {names}, got {name!r}")
    return name


def _options(text: str, parts: list[str]) -> list[tuple[str, str]]:
    """``KEY=VALUE`` pairs of the parts after the filter (``guard=HOW:K`` keeps its ``:K``)."""
    pairs: list[tuple[str, str]] = []
    for part in parts:
        if "=" not in part:
            if pairs and pairs[-1][0] == "guard" and ":" not in pairs[-1][1]:
                pairs[-1] = ("guard", f"{pairs[-1][1]}:{part}")
                continue
            what = f"option {part!r} has no value" if part else "an empty option"
            raise ValueError(f"filter {text!r}: {what}; options are KEY=VALUE after ':'")
        key, _, value = part.partition("=")
        pairs.append((key.strip(), value.strip()))
    return pairs


def _value(text: str, key: str, value: str) -> dict[str, Any]:
    """The :class:`CellSpec` fields of one option."""
    if key in NUMBER_KEYS:
        allowed, what = NUMBER_KEYS[key]
        number = _number(value)
        if number is None or not math.isfinite(number) or not allowed(number):
            raise ValueError(f"filter {text!r}: {key} must be {what}, got {value!r}")
        return {KEY_FIELDS[key][0]: number}
    if key == "reg":
        if value not in ("on", "off"):
            raise ValueError(f"filter {text!r}: reg must be on or off, got {value!r}")
        return {"regularise": value == "on"}
    if key == "init":
        if not value.isdigit() or not 1 <= int(value) <= MAX_INIT_SCANS:
            raise ValueError(
                f"filter {text!r}: init must be an integer in [1, {MAX_INIT_SCANS}], got {value!r}"
            )
        return {"init_scans": int(value)}
    return _guard(text, value)


def _guard(text: str, value: str) -> dict[str, Any]:
    if value == "off":
        return {"gate_max_consecutive": 0}
    how, colon, count = value.partition(":")
    if how not in GATE_GUARDS or (colon and not (count.isdigit() and int(count) >= 1)):
        raise ValueError(
            f"filter {text!r}: guard must be off, HOW or HOW:K with HOW one of "
            f"{', '.join(GATE_GUARDS)} and K >= 1 gated bearings in a row (off: a hard "
            f"gate), got {value!r}"
        )
    return {
        "gate_guard": how,
        "gate_max_consecutive": int(count) if colon else GATE_MAX_CONSECUTIVE,
    }


def _number(text: str) -> float | None:
    try:
        return float(text)
    except ValueError:
        return None
