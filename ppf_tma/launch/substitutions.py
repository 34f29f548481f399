"""Substitutions of ROS 2 launch files: ``$(var NAME)``, ``$(env NAME [DEFAULT])``,
``$(find-pkg-share PACKAGE)``.

The syntax is that of the launch frontend (``launch/share/launch/frontend/grammar.lark`` and
``launch/frontend/parse_substitution.py`` of ros2/launch): text with ``$(name arg ...)``
inside; arguments are separated by one space and are either unquoted (no space, quote or
parenthesis; substitutions may nest) or a whole single- or double-quoted string (which may
hold spaces and substitutions); a backslash makes the next character literal (``\\$(`` is the
text ``$(``).  Their meaning follows ``launch.substitutions.LaunchConfiguration`` and
``EnvironmentVariable`` (a missing variable without a default is an error) and
``launch_ros.substitutions.FindPackageShare``.  Any other substitution is refused by name.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Protocol

from ppf_tma.launch.ament import PackageNotFound, package_share

SUPPORTED = ("var", "env", "find-pkg-share")
"""The substitutions ``ppf-tma launch`` performs."""


class SubstitutionError(ValueError):
    """A substitution that is malformed, unsupported or cannot be performed."""


@dataclass(frozen=True)
class Substitution:
    """``$(name arg ...)``: *args* are each a list of parts (text and substitutions)."""

    name: str
    args: tuple[tuple[Part, ...], ...]


Part = str | Substitution
"""A piece of an attribute's value: literal text or a substitution."""


class Scope(Protocol):
    """What substitutions read: launch configurations, the environment, the ament index."""

    @property
    def configurations(self) -> Mapping[str, str]:
        """Launch configurations (arguments, ``let``s, ``ros_namespace``)."""

    @property
    def environment(self) -> Mapping[str, str]:
        """The environment the nodes get (``AMENT_PREFIX_PATH`` included)."""


class _Parser:
    """A recursive-descent reader of the frontend grammar (see the module doc)."""

    def __init__(self, text: str) -> None:
        self.text = text
        self.pos = 0

    def fail(self, what: str) -> SubstitutionError:
        return SubstitutionError(f"{what} at character {self.pos + 1} of {self.text!r}")

    def peek(self, k: int = 0) -> str:
        i = self.pos + k
        return self.text[i] if i < len(self.text) else ""

    def at_substitution(self) -> bool:
        return self.peek() == "$" and self.peek(1) == "("

    def template(self) -> list[Part]:
        """The whole value: text with substitutions."""
        return self.parts(None, "")

    def parts(self, quote: str | None, stops: str) -> list[Part]:
        """Text and substitutions up to the end or an unescaped character of *stops*, which is
        not taken (a backslash makes the next character text).

        :param quote: the quote the parts are inside, if any (their substitutions' too).
        :param stops: the characters that end the parts.
        """
        parts: list[Part] = []
        buf: list[str] = []
        while self.peek() and self.peek() not in stops:
            if self.peek() == "\\" and self.peek(1):
                buf.append(self.peek(1))
                self.pos += 2
            elif self.at_substitution():
                _flush(buf, parts)
                parts.append(self.substitution(quote))
            else:
                buf.append(self.peek())
                self.pos += 1
        _flush(buf, parts)
        return parts

    def substitution(self, quote: str | None) -> Substitution:
        """``$(name arg ...)``, from its ``$``; *quote*: the quote it is inside, if any."""
        self.pos += 2
        start = self.pos
        while self.peek() and (self.peek().isalnum() or self.peek() in "_-"):
            self.pos += 1
        name = self.text[start : self.pos]
        if not name or not name[0].isalpha():
            raise self.fail("expected a substitution name after '$('")
        args: list[tuple[Part, ...]] = []
        while self.peek() == " ":
            self.pos += 1
            args.append(tuple(self.argument(quote)))
        if self.peek() != ")":
            raise self.fail(f"expected ')' to close $({name}")
        self.pos += 1
        return Substitution(name, tuple(args))

    def argument(self, quote: str | None) -> list[Part]:
        """One argument: unquoted parts, or (outside quotes) a whole quoted string."""
        if quote is None and self.peek() in ("'", '"'):
            return self.quoted(self.peek())
        parts = self.parts(quote, " ()" + ("'\"" if quote is None else quote))
        if not parts:
            raise self.fail("expected an argument")
        return parts

    def quoted(self, quote: str) -> list[Part]:
        """A quoted argument, from its opening quote."""
        self.pos += 1
        parts = self.parts(quote, quote)
        if not self.peek():
            raise self.fail(f"unterminated {quote} quote")
        self.pos += 1
        return parts


def _flush(buf: list[str], parts: list[Part]) -> None:
    if buf:
        parts.append("".join(buf))
        buf.clear()


def parse(text: str) -> list[Part]:
    """Split an attribute value into text and substitutions.

    :param text: the value as written in the file.
    :raises SubstitutionError: for malformed syntax (with the character position) or a
        substitution other than those of :data:`SUPPORTED`.
    """
    parts = _Parser(text).template()
    _check_supported(parts)
    return parts


def _check_supported(parts: list[Part] | tuple[Part, ...]) -> None:
    for part in parts:
        if isinstance(part, Substitution):
            if part.name not in SUPPORTED:
                raise SubstitutionError(
                    f"substitution $({part.name}) is not supported by ppf-tma launch "
                    f"(supported: {', '.join(f'$({s})' for s in SUPPORTED)})"
                )
            for arg in part.args:
                _check_supported(arg)


def evaluate(parts: list[Part] | tuple[Part, ...], scope: Scope) -> str:
    """Perform the substitutions of *parts* and join the result.

    :param parts: from :func:`parse`.
    :param scope: configurations, environment and ament index.
    :raises SubstitutionError: for an unsupported substitution, a missing configuration or
        environment variable (without a default), or a package not in the index.
    """
    return "".join(p if isinstance(p, str) else _perform(p, scope) for p in parts)


def substitute(text: str, scope: Scope) -> str:
    """:func:`parse` and :func:`evaluate` in one.

    :param text: an attribute value.
    :param scope: configurations, environment and ament index.
    """
    return evaluate(parse(text), scope)


def _perform(sub: Substitution, scope: Scope) -> str:
    if sub.name == "var":  # the default is performed only when needed, as launch does
        _arity(sub, list(sub.args), 1, 2)
        name = evaluate(sub.args[0], scope)
        value = scope.configurations.get(name)
        if value is None:
            if len(sub.args) == 2:
                return evaluate(sub.args[1], scope)
            raise SubstitutionError(f"launch configuration '{name}' does not exist")
        return value
    args = [evaluate(a, scope) for a in sub.args]
    if sub.name == "env":
        _arity(sub, args, 1, 2)
        env_value = scope.environment.get(args[0], args[1] if len(args) == 2 else None)
        if env_value is None:
            raise SubstitutionError(f"environment variable '{args[0]}' does not exist")
        return env_value
    if sub.name == "find-pkg-share":
        _arity(sub, args, 1, 1)
        try:
            return str(package_share(args[0], scope.environment.get("AMENT_PREFIX_PATH", "")))
        except PackageNotFound as exc:
            raise SubstitutionError(f"$(find-pkg-share {args[0]}): {exc}") from None
    raise SubstitutionError(
        f"substitution $({sub.name}) is not supported by ppf-tma launch "
        f"(supported: {', '.join(f'$({s})' for s in SUPPORTED)})"
    )


def _arity(sub: Substitution, args: Sequence[object], low: int, high: int) -> None:
    if not low <= len(args) <= high:
        expected = str(low) if low == high else f"{low} or {high}"
        raise SubstitutionError(f"$({sub.name}) expects {expected} argument(s), got {len(args)}")
