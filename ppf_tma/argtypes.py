"""Argument types shared by the ``ppf-tma`` subcommands (argparse ``type=`` callables).

Each raises :class:`argparse.ArgumentTypeError` with the value it refused, so argparse
prints one line and exits with status 2.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

T = TypeVar("T")


def _number(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None


def positive_float(text: str) -> float:
    """A finite number > 0."""
    value = _number(text)
    if not math.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text!r}")
    return value


def nonnegative_float(text: str) -> float:
    """A finite number >= 0."""
    value = _number(text)
    if not math.isfinite(value) or value < 0:
        raise argparse.ArgumentTypeError(f"must be a finite number >= 0, got {text!r}")
    return value


def unit_fraction(text: str) -> float:
    """A number in [0, 1] (``--outlier-fraction``, ``--detection-probability``)."""
    value = _number(text)
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"must be in [0, 1], got {text!r}")
    return value


def float_or_inf(text: str) -> float:
    """A number > 0, or ``inf`` (also ``infinity``, ``∞``): degrees of freedom."""
    if text.strip().lower() in ("inf", "infinity", "∞"):
        return math.inf
    value = _number(text)
    if math.isnan(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"must be > 0 or 'inf', got {text!r}")
    return value


def _integer_at_least(text: str, low: int) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if value < low:
        raise argparse.ArgumentTypeError(f"must be >= {low}, got {text!r}")
    return value


def positive_int(text: str) -> int:
    """An integer >= 1."""
    return _integer_at_least(text, 1)


def nonnegative_int(text: str) -> int:
    """An integer >= 0."""
    return _integer_at_least(text, 0)


def list_of(kind: Callable[[str], T]) -> Callable[[str], list[T]]:
    """A comma-separated list of values of *kind*."""

    def parse(text: str) -> list[T]:
        items = [item.strip() for item in text.split(",") if item.strip()]
        if not items:
            raise argparse.ArgumentTypeError("empty list")
        return [kind(item) for item in items]

    return parse


def add_rtol_option(parser: argparse.ArgumentParser, rtol: float, help_text: str) -> None:
    """The ``--rtol [R]`` of a comparing command (``bag compare``, ``compare``): 0, bytes
    equal, by default; given without a value, *rtol* (its tolerance of
    :mod:`ppf_tma.core.tolerance`).

    :param parser: the command's parser.
    :param rtol: the tolerance of a bare ``--rtol``.
    :param help_text: what the tolerance compares.
    """
    parser.add_argument(
        "--rtol",
        type=nonnegative_float,
        nargs="?",
        const=rtol,
        default=0.0,
        metavar="R",
        help=help_text,
    )


def add_params_option(parser: argparse.ArgumentParser, help_text: str) -> None:
    """The ``--params FILE`` of a command that runs a node's code: the node's ROS 2 params
    file, read as the node reads it (default None: the command's own defaults).

    :param parser: the command's parser.
    :param help_text: whose file, and what it sets.
    """
    parser.add_argument("--params", type=Path, default=None, help=help_text)
