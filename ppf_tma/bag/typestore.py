"""The rosbags typestore of the bag tools: the standard ROS 2 types plus ``ppf_tma_msgs``.

Our types come from the ``.msg`` files of ``msg_defs/msg`` (the one source of truth, also used to
build the ROS 2 interface package): from the repository checkout, or from
``share/ppf_tma/msg_defs/msg`` of an installed ppf_tma.  The standard types are rosbags' store
of ROS 2 Kilted (or the newest ROS 2 store of the installed rosbags).  Types that neither knows
(e.g. a topic seen by ``record``) can be added from ``share/<pkg>/msg/<Name>.msg`` of an ament
prefix, or from the definitions embedded in a bag.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Iterable, Sequence
from functools import lru_cache
from pathlib import Path

from rosbags.interfaces import Nodetype
from rosbags.interfaces.typing import Typesdict
from rosbags.typesys import Stores, TypesysError, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from ppf_tma.bag.errors import BagError

MSG_PACKAGE = "ppf_tma_msgs"
MSG_DEFS_ENV = "PPF_TMA_MSG_DEFS"
_REPO_MSG_DEFS = Path(__file__).resolve().parents[2] / "msg_defs" / "msg"


def standard_store() -> Stores:
    """The rosbags store of standard types: ROS 2 Kilted, else the newest ROS 2 one.

    :returns: a member of :class:`rosbags.typesys.Stores`.
    """
    kilted = getattr(Stores, "ROS2_KILTED", None)
    if kilted is not None:
        return kilted
    ros2 = [s for s in Stores if s.name.startswith("ROS2_")]
    return ros2[-1]  # Stores lists the distributions in release order


def ament_prefixes() -> list[Path]:
    """The install prefixes to search: ``AMENT_PREFIX_PATH`` entries, then ``sys.prefix``.

    :returns: existing directories, first match wins.
    """
    raw = os.environ.get("AMENT_PREFIX_PATH", "")
    paths = [Path(p) for p in raw.split(os.pathsep) if p]
    paths.append(Path(sys.prefix))
    seen: list[Path] = []
    for p in paths:
        if p.is_dir() and p not in seen:
            seen.append(p)
    return seen


def find_msg_defs() -> Path:
    """The directory holding ``Bearing.msg`` and ``TrackEstimate.msg``.

    Order: ``$PPF_TMA_MSG_DEFS``, the repository checkout, ``share/ppf_tma/msg_defs/msg`` of
    each ament prefix.

    :returns: the directory.
    :raises BagError: when none has ``.msg`` files.
    """
    candidates: list[Path] = []
    if os.environ.get(MSG_DEFS_ENV):
        candidates.append(Path(os.environ[MSG_DEFS_ENV]))
    candidates.append(_REPO_MSG_DEFS)
    candidates += [p / "share" / "ppf_tma" / "msg_defs" / "msg" for p in ament_prefixes()]
    for c in candidates:
        if c.is_dir() and any(c.glob("*.msg")):
            return c
    raise BagError(
        "cannot find the ppf_tma_msgs .msg files (looked in "
        + ", ".join(str(c) for c in candidates)
        + ")"
    )


def msg_types_from_dir(directory: Path, package: str = MSG_PACKAGE) -> Typesdict:
    """Parse every ``.msg`` file of *directory* as ``<package>/msg/<stem>``.

    :param directory: folder of ``.msg`` files.
    :param package: the interface package name.
    :returns: a rosbags types dict (type name -> parse tree).
    """
    types: Typesdict = {}
    for path in sorted(directory.glob("*.msg")):
        types.update(get_types_from_msg(path.read_text(encoding="utf-8"), _name(package, path)))
    return types


def _name(package: str, path: Path) -> str:
    return f"{package}/msg/{path.stem}"


def empty_store() -> Typestore:
    """A typestore without any type (to fill from ament shares or bag definitions)."""
    return get_typestore(Stores.EMPTY)


@lru_cache(maxsize=1)
def _base_store() -> Typestore:
    store = get_typestore(standard_store())
    try:
        store.register(msg_types_from_dir(find_msg_defs()))
    except TypesysError as exc:
        raise BagError(f"cannot register the ppf_tma_msgs types: {exc}") from None
    return store


def typestore() -> Typestore:
    """The shared typestore (standard types + ``ppf_tma_msgs``), built once per process.

    :returns: the typestore; types added later (:func:`add_types_from_share`,
        :func:`add_types_from_definition`) are added to this same store.
    """
    return _base_store()


def nested_type_names(store: Typestore, typename: str) -> set[str]:
    """Names of the message types referenced by *typename*'s fields (one level).

    :param store: a typestore that knows *typename*.
    :param typename: e.g. ``nav_msgs/msg/Odometry``.
    :returns: the referenced type names.
    """
    names: set[str] = set()
    for _, desc in store.fielddefs[typename][1]:
        if desc[0] == Nodetype.NAME:
            names.add(desc[1])
        elif desc[0] in (Nodetype.ARRAY, Nodetype.SEQUENCE):
            sub, _ = desc[1]
            if sub[0] == Nodetype.NAME:
                names.add(sub[1])
    return names


def is_complete(store: Typestore, typename: str) -> bool:
    """Whether *typename* and every type it references (recursively) are in *store*.

    :param store: the typestore.
    :param typename: a message type name.
    :returns: True when it can be (de)serialised and its definition generated.
    """
    return not _missing(store, typename)


def _share_msg_file(typename: str, prefixes: Sequence[Path]) -> Path | None:
    parts = typename.split("/")
    if len(parts) != 3 or parts[1] != "msg" or not parts[0] or not parts[2]:
        return None
    pkg, _, name = parts
    for p in prefixes:
        f = p / "share" / pkg / "msg" / f"{name}.msg"
        if f.is_file():
            return f
    return None


def add_types_from_share(typenames: Iterable[str], store: Typestore | None = None) -> set[str]:
    """Add types (and what they reference) from ``share/<pkg>/msg/*.msg`` of the ament prefixes.

    This is how ``ros2 bag record`` finds definitions: from the installed interface packages.

    :param typenames: wanted type names (``pkg/msg/Name``).
    :param store: the typestore (default: :func:`typestore`).
    :returns: the wanted names that are now complete in the store.
    """
    store = store or typestore()
    prefixes = ament_prefixes()
    todo = [t for t in typenames if not is_complete(store, t)]
    for _ in range(64):  # depth bound: each round adds at least one level of references
        missing = {n for t in todo for n in _missing(store, t)}
        if not missing:
            break
        found: Typesdict = {}
        for name in missing:
            f = _share_msg_file(name, prefixes)
            if f is not None:
                found.update(get_types_from_msg(f.read_text(encoding="utf-8"), name))
        if not found:
            break
        try:
            store.register(found)
        except TypesysError:
            break
    return {t for t in typenames if is_complete(store, t)}


def _missing(store: Typestore, typename: str) -> set[str]:
    todo, seen, missing = [typename], set(), set()
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        seen.add(name)
        if name not in store.fielddefs:
            missing.add(name)
        else:
            todo += nested_type_names(store, name)
    return missing


def add_types_from_definition(
    typename: str, definition: str, store: Typestore | None = None
) -> bool:
    """Add *typename* from a bag's embedded ``ros2msg`` definition (with its ``MSG:`` parts).

    :param typename: the connection's type name.
    :param definition: the embedded definition text.
    :param store: the typestore (default: :func:`typestore`).
    :returns: True when the type is complete in the store afterwards.
    """
    store = store or typestore()
    if is_complete(store, typename):
        return True
    if not definition.strip():
        return False
    try:
        types = get_types_from_msg(definition, typename)
        store.register({k: v for k, v in types.items() if k not in store.fielddefs})
    except (TypesysError, ValueError, KeyError):
        return False
    return is_complete(store, typename)


def definition(typename: str, store: Typestore | None = None) -> tuple[str, str]:
    """The full ``ros2msg`` definition (with ``MSG:`` parts) and the RIHS01 hash of a type.

    :param typename: a complete type of the store.
    :param store: the typestore (default: :func:`typestore`).
    :returns: ``(definition, "RIHS01_…")``.
    """
    store = store or typestore()
    text, _ = store.generate_msgdef(typename, ros_version=2)
    return text, store.hash_rihs01(typename)
