"""The one error type users see: a one-line message saying what went wrong and where."""

from __future__ import annotations


class NarrobError(Exception):
    """A user-facing error. The CLI prints ``error: <message>`` and exits non-zero.

    The message should name the thing at fault and where (a file and a line, a joint, a
    field), in one line.
    """


def check(condition: bool, message: str) -> None:
    """Raise :class:`NarrobError` with ``message`` unless ``condition`` holds."""
    if not condition:
        raise NarrobError(message)
