"""What a failure says, whatever raised it.

Plugins are other people's code: an exception whose ``__str__`` raises or
returns pages, a name with control characters. Every place that reports a
failure in one line - a module that crashed, an action that raised, a
plugin that did not import - says it through :func:`describe`, which never
raises and always returns one printable line.
"""

from __future__ import annotations

from ..fileio import printable

#: the longest message kept from an exception (the traceback, where kept, has the rest)
MAX_MESSAGE = 300


def message(exc: BaseException) -> str:
    """``str(exc)`` on one printable line of at most :data:`MAX_MESSAGE` characters; never raises."""
    try:
        text = str(exc)
    except Exception:  # noqa: BLE001 - a __str__ that raises is the plugin's bug, not ours
        text = "(its message cannot be shown: str() raised)"
    text = printable(" ".join(text.split()) if "\n" in text or "\r" in text else text)
    return text if len(text) <= MAX_MESSAGE else text[: MAX_MESSAGE - 4] + " ..."


def describe(exc: BaseException) -> str:
    """``Type: message`` of ``exc`` on one printable line; never raises."""
    try:
        name = type(exc).__name__
    except Exception:  # noqa: BLE001 - a hostile metaclass
        name = "exception"
    text = message(exc)
    return f"{name}: {text}" if text else name
