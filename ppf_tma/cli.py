"""The ``ppf-tma`` command: subcommands registered by the core, ROS and bag layers.

Each layer has a ``commands`` module with ``register(subparsers)``; importing it must be cheap
(no rclpy, no rosbags at import time), so that ``ppf-tma --help`` works everywhere.  The
modules are named here and imported by name so that a missing optional layer only removes its
subcommands.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from collections.abc import Sequence

import ppf_tma

COMMAND_MODULES = (
    "ppf_tma.commands",
    "ppf_tma.study_commands",
    "ppf_tma.launch.commands",
    "ppf_tma.bag.commands",
)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every registered subcommand."""
    parser = argparse.ArgumentParser(
        prog="ppf-tma",
        description="Robust bearings-only target motion analysis with the possibility "
        "particle filter.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {ppf_tma.__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name != name:
                raise
            continue
        module.register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``ppf-tma``.

    :param argv: arguments (default: ``sys.argv[1:]``).
    :returns: the exit status.
    """
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.handler(args) or 0)
    except (ValueError, OSError) as exc:
        print(f"ppf-tma {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"ppf-tma {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
