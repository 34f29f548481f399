"""The one error type of the bag tools: a problem with a bag or with the user's input."""

from __future__ import annotations


class BagError(Exception):
    """A missing, truncated or corrupt bag, an unknown storage or type, a missing topic.

    The message is one line that names the problem (the commands print it and exit non-zero).
    """

    def __init__(self, message: str) -> None:
        super().__init__(one_line(message))


def one_line(text: object) -> str:
    """Collapse *text* to a single line (exception texts may hold newlines).

    :param text: anything printable.
    :returns: the text with runs of whitespace replaced by one space.
    """
    return " ".join(str(text).split())
