"""``ppf-tma launch``: run a ROS 2 launch XML file here, where ``ros2 launch`` is not installed.

``ppf-tma launch PACKAGE FILE [name:=value ...]`` or ``ppf-tma launch PATH [name:=value ...]``
reads the file as ``ros2 launch`` would (the subset of :mod:`ppf_tma.launch.interpreter`),
then starts its nodes as processes (:class:`~ppf_tma.launch.session.LaunchSession`) on
loopback-only DDS in the ROS domain ``--domain-id`` (default ``$ROS_DOMAIN_ID``, else 0), and
runs until they have all exited or Ctrl-C / SIGTERM, which stops each node (SIGINT, then
SIGKILL after 5 s).  ``-s`` lists the file's arguments, ``-p`` prints the command line of
each node without starting anything.  Exit status: 0 when every node exited with 0.
"""

from __future__ import annotations

import argparse
import os
import signal
import socket
import tempfile
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml  # type: ignore[import-untyped]

from ppf_tma.interface.dds_io import profile_variable
from ppf_tma.interface.stop_signal import StopSignal
from ppf_tma.launch.ament import find_share_file
from ppf_tma.launch.interpreter import ArgDecl, LaunchPlan, declared_args, describe
from ppf_tma.launch.procs import ros_env
from ppf_tma.launch.session import LaunchSession


def register(subparsers: Any) -> None:
    """Add ``launch`` to the ``ppf-tma`` parser.

    :param subparsers: the ``add_subparsers()`` object of ``ppf-tma``.
    """
    cmd = subparsers.add_parser(
        "launch",
        help="run a ROS 2 launch XML file (e.g. ppf_tma tracking.launch.xml) without ros2 launch",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    cmd.add_argument("target", metavar="PACKAGE_OR_PATH", help="a package, or a launch file")
    cmd.add_argument(
        "rest",
        nargs=argparse.REMAINDER,
        metavar="FILE_OR_ARG",
        help="the launch file's name (after a package), then name:=value launch arguments "
        "(the options may come anywhere)",
    )
    _add_options(cmd)
    cmd.set_defaults(handler=run_launch)


def _add_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("-s", "--show-args", action="store_true", help="list the file's arguments")
    parser.add_argument(
        "-p",
        "--print",
        dest="print_only",
        action="store_true",
        help="print each node's command line and parameters; start nothing",
    )
    parser.add_argument(
        "-a",
        "--show-all-subprocesses-output",
        dest="all_output",
        action="store_true",
        help="show every node's output on the screen, whatever its output attribute",
    )
    parser.add_argument(
        "--domain-id",
        type=int,
        default=None,
        help="ROS domain of the nodes (default: $ROS_DOMAIN_ID, else 0)",
    )
    parser.add_argument(
        "--log-dir",
        type=Path,
        default=None,
        help="where each node's log and its params files go (default: a new directory below "
        "$ROS_LOG_DIR or ~/.ros/log)",
    )


_LATE_OPTIONS = argparse.ArgumentParser(add_help=False)
_add_options(_LATE_OPTIONS)
"""The options again, for those given after the file (argparse stops at the first argument)."""


def parse_launch_arguments(items: Sequence[str]) -> dict[str, str]:
    """``name:=value`` items, as ``ros2launch.api.parse_launch_arguments`` reads them.

    :param items: the command-line items after the file.
    :raises ValueError: for an item without ``:=`` (or with an empty name).
    """
    parsed: dict[str, str] = {}
    for item in items:
        name, sep, value = item.partition(":=")
        if not sep or not name or (not value and item.count(":=") == 1):
            raise ValueError(f"malformed launch argument {item!r}, expected format name:=value")
        parsed[name] = value  # the last one wins, as in ros2 launch
    return parsed


def resolve_target(
    target: str, rest: Sequence[str], env: Mapping[str, str]
) -> tuple[Path, list[str]]:
    """The launch file and the launch arguments, from ``PATH args`` or ``PACKAGE FILE args``.

    :param target: the first positional argument.
    :param rest: the others.
    :param env: its ``AMENT_PREFIX_PATH`` finds a package's share directory.
    :raises ValueError: for a package without a file name.
    :raises LookupError: for a package or file not found.
    """
    if Path(target).is_file():
        return Path(target), list(rest)
    if not rest or ":=" in rest[0]:
        raise ValueError(
            f"{target!r} is not a file; give a launch file (ppf-tma launch PATH) or a package "
            "and a file name (ppf-tma launch ppf_tma tracking.launch.xml)"
        )
    return find_share_file(target, rest[0], env.get("AMENT_PREFIX_PATH", "")), list(rest[1:])


def default_domain() -> int:
    """``$ROS_DOMAIN_ID`` when it is a number, else 0 (ROS 2's default)."""
    text = os.environ.get("ROS_DOMAIN_ID", "").strip()
    return int(text) if text.isdigit() else 0


def default_log_dir() -> Path:
    """``<ROS_LOG_DIR or ~/.ros/log>/<time>-<host>-<pid>`` (as ros2 launch names its own)."""
    base = os.environ.get("ROS_LOG_DIR") or str(Path.home() / ".ros" / "log")
    stamp = time.strftime("%Y-%m-%d-%H-%M-%S")
    return Path(base) / f"{stamp}-{socket.gethostname()}-{os.getpid()}"


def args_lines(args: Sequence[ArgDecl]) -> list[str]:
    """The ``-s`` listing: each argument once (its first declaration), as ros2 launch prints."""
    lines = ["Arguments (pass arguments as '<name>:=<value>'):", ""]
    seen: set[str] = set()
    for arg in args:
        if arg.name in seen:
            continue
        seen.add(arg.name)
        lines.append(f"    '{arg.name}':")
        lines.append(f"        {arg.description or 'no description given'}")
        default = "required" if arg.default is None else f"default: '{arg.default}'"
        lines.append(f"        ({default})")
        lines.append("")
    return lines


def print_lines(plan: LaunchPlan) -> list[str]:
    """The ``-p`` listing: each node's command line, its parameters written out."""
    lines: list[str] = []
    with tempfile.TemporaryDirectory(prefix="ppf_tma_launch_print_") as tmp:
        for k, node in enumerate(plan.nodes, start=1):
            cmd = node.command(Path(tmp))
            shown = []
            for part in cmd:
                if part.startswith(tmp):
                    document = yaml.safe_load(Path(part).read_text(encoding="utf-8"))
                    shown.append(f"<launch_params {_flow(document)}>")
                else:
                    shown.append(part)
            respawn = ""
            if node.respawn:
                most = node.respawn_max_retries
                respawn = f" (respawn after {node.respawn_delay:g} s" + (
                    f", at most {most} times)" if most >= 0 else ")"
                )
            lines.append(f"[{node.executable.name}-{k}] {node.where}{respawn}")
            lines.append("  " + " ".join(shown))
    lines += [f"warning: {w}" for w in plan.warnings]
    return lines


def _flow(document: Any) -> str:
    return yaml.safe_dump(document, default_flow_style=True, width=1 << 16).strip()


def run_launch(args: argparse.Namespace) -> int:
    """``ppf-tma launch``: see the module doc.

    :param args: parsed arguments (:func:`register`).
    :returns: 0 when every node exited with status 0, else 1.
    """
    late, positional = _LATE_OPTIONS.parse_known_args(args.rest)
    for name, value in vars(late).items():
        if value not in (None, False):
            setattr(args, name, value)
    args.rest = positional
    domain = args.domain_id if args.domain_id is not None else default_domain()
    log_dir = args.log_dir or default_log_dir()
    env = ros_env(domain, log_dir=None if args.show_args or args.print_only else log_dir)
    try:
        path, rest = resolve_target(args.target, args.rest, env)
    except LookupError as exc:  # the package or the file is not in the ament index
        raise ValueError(exc.args[0] if exc.args else str(exc)) from None
    if args.show_args:
        print("\n".join(args_lines(declared_args(path, env))))
        return 0
    plan = describe(path, parse_launch_arguments(rest), env)
    if args.print_only:
        print("\n".join(print_lines(plan)))
        return 0
    return run_plan(plan, env, log_dir, args.all_output)


def run_plan(plan: LaunchPlan, env: Mapping[str, str], log_dir: Path, all_output: bool) -> int:
    """Start *plan*'s nodes and supervise them until they exit or a stop signal arrives.

    :param plan: the evaluated launch file.
    :param env: the nodes' environment.
    :param log_dir: the session's log directory.
    :param all_output: show every node's output.
    :returns: 0 when every node exited with status 0, else 1.
    """
    session = LaunchSession(env, log_dir=log_dir, keep_lines=False, all_output=all_output)
    session.say("launch", f"All log files can be found below {log_dir}")
    session.say(
        "launch",
        f"ROS domain {env['ROS_DOMAIN_ID']}, DDS on loopback only "
        f"(ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, {env.get(profile_variable(env))})",
    )
    # Recorded, not raised (a handler raising inside an output lock hung the launcher with its
    # nodes running); a second Ctrl-C is recorded too: it must not orphan nodes.
    received = StopSignal().install((signal.SIGINT, signal.SIGTERM, signal.SIGHUP))
    try:
        session.start(plan)
        while not received.requested and not session.wait(timeout=0.1):
            pass
        if received.name == "SIGINT":
            session.say("launch", "user interrupted with ctrl-c (SIGINT)", "WARNING")
        elif received.name is not None:
            session.say("launch", f"{received.name} received, stopping the nodes", "WARNING")
    finally:
        codes = session.stop()
        received.restore()
    failed = {name: rc for name, rc in codes.items() if rc != 0}
    if failed:
        session.say("launch", f"nodes that did not exit cleanly: {failed}", "ERROR")
        return 1
    return 0
