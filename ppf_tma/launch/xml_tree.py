"""Read a ROS 2 launch XML file into elements that know their line (for error messages).

The ``launch_xml`` package reads the file with :mod:`xml.etree.ElementTree`, which keeps no
line numbers; the same document is read here with :mod:`xml.parsers.expat` so that every
error of ``ppf-tma launch`` can say ``FILE:LINE``.  Text between elements and comments carry
nothing in launch XML and are dropped.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from xml.parsers import expat


class LaunchFileError(ValueError):
    """A launch file that cannot be run: the message names the file, the line and the cause."""


@dataclass
class Element:
    """One XML element of a launch file.

    :param tag: the element's name (``node``, ``arg``, ...).
    :param attrs: its attributes, as written.
    :param line: the line of its start tag.
    :param path: the file it is in.
    :param children: the elements inside it, in order.
    """

    tag: str
    attrs: dict[str, str]
    line: int
    path: Path
    children: list[Element] = field(default_factory=list)

    @property
    def where(self) -> str:
        """``FILE:LINE`` of the start tag."""
        return f"{self.path}:{self.line}"

    def error(self, message: str) -> LaunchFileError:
        """An error about this element: ``FILE:LINE: <tag>: message``.

        :param message: what is wrong.
        """
        return LaunchFileError(f"{self.where}: <{self.tag}>: {message}")

    def check(self, allowed: frozenset[str], required: frozenset[str] = frozenset()) -> None:
        """Refuse attributes outside *allowed* and missing *required* ones.

        :param allowed: the attributes this runner knows for the element.
        :param required: those that must be present.
        :raises LaunchFileError: naming the attribute.
        """
        unknown = sorted(set(self.attrs) - allowed)
        if unknown:
            raise self.error(
                f"attribute {', '.join(repr(a) for a in unknown)} is not supported by "
                f"ppf-tma launch (supported: {', '.join(sorted(allowed)) or 'none'})"
            )
        missing = sorted(required - set(self.attrs))
        if missing:
            raise self.error(f"missing attribute {', '.join(repr(a) for a in missing)}")

    def check_children(self, allowed: frozenset[str]) -> None:
        """Refuse child elements outside *allowed*.

        :param allowed: the child tags this runner knows inside the element.
        :raises LaunchFileError: naming the first unknown child and its line.
        """
        for child in self.children:
            if child.tag not in allowed:
                inside = ", ".join(sorted(allowed)) or "none"
                raise child.error(
                    f"not supported inside <{self.tag}> by ppf-tma launch (supported: {inside})"
                )


def load_xml(path: Path) -> Element:
    """Parse a launch XML file.

    :param path: the file.
    :returns: its root element (``<launch>`` in a valid file; the caller checks).
    :raises LaunchFileError: for an unreadable file or malformed XML (with the line).
    """
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise LaunchFileError(f"cannot read launch file {path}: {exc.strerror}") from None
    parser = expat.ParserCreate()
    stack: list[Element] = []
    roots: list[Element] = []

    def start(tag: str, attrs: dict[str, str]) -> None:
        element = Element(tag, dict(attrs), parser.CurrentLineNumber, path)
        (stack[-1].children if stack else roots).append(element)
        stack.append(element)

    def end(tag: str) -> None:
        stack.pop()

    parser.StartElementHandler = start
    parser.EndElementHandler = end
    try:
        parser.Parse(data, True)
    except expat.ExpatError as exc:
        raise LaunchFileError(
            f"{path}:{exc.lineno}: malformed XML: {expat.ErrorString(exc.code)}"
        ) from None
    return roots[0]
