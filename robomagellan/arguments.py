"""The command line's argument types, for ``robomagellan.cli`` and every subcommand module.

Each is an ``argparse`` type: it turns the text into a value or raises
``ArgumentTypeError`` with a message that says what was expected.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable


def positive_number(text: str) -> float:
    """An argparse type: a finite number > 0 (other subcommands use it too)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not value > 0 or value != value or value == float("inf"):
        raise argparse.ArgumentTypeError(f"must be a positive number, got {text!r}")
    return value


#: the controller's fastest tick (Hz): 20 is the thesis's; no sensor it reads is faster than 200
MAX_RATE = 200.0
#: the longest run (s): a day, simulated or on the robot
MAX_DURATION = 86400.0
#: seeds are 0 .. 2^63 - 1: numpy's generators take any, the run's JSON report a 64-bit integer
MAX_SEED = 2**63 - 1


def at_most(limit: float, unit: str, why: str) -> Callable[[str], float]:
    """An argparse type: a finite number > 0 and <= ``limit`` (``why`` says why that is the limit)."""

    def parse(text: str) -> float:
        value = positive_number(text)
        if value > limit:
            raise argparse.ArgumentTypeError(f"must be at most {limit:g} {unit} ({why}), got {text!r}")
        return value

    return parse


rate_hz = at_most(MAX_RATE, "Hz", "a behaviour's lines need no faster tick than the sensors they read")
duration_s = at_most(MAX_DURATION, "s", "a day")


def seed(text: str) -> int:
    """An argparse type: a seed, a whole number from 0 to :data:`MAX_SEED`."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if not 0 <= value <= MAX_SEED:
        raise argparse.ArgumentTypeError(f"a seed is a whole number from 0 to 2^63 - 1, got {text!r}")
    return value


def count(text: str, minimum: int = 1) -> int:
    """An argparse type: a whole number >= 1 (seeds, runs at a time)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < minimum:
        raise argparse.ArgumentTypeError(f"expected at least {minimum}, got {value}")
    return value


def count_or_none(text: str) -> int:
    """An argparse type: a whole number >= 0 (0: none at all)."""
    return count(text, minimum=0)


def serial_port_argument(text: str, example: str) -> tuple[str, int | None]:
    """``PORT`` or ``PORT:BAUD`` -> (port, baud or None). A pyserial URL (``socket://host:port``) takes no baud."""
    if "://" in text:
        return text, None
    port, colon, baud = text.rpartition(":")
    if not colon:
        return text, None
    if not port or not baud.isdigit() or not 300 <= int(baud) <= 921600:
        raise argparse.ArgumentTypeError(f"expected PORT or PORT:BAUD (e.g. {example}), got {text!r}")
    return port, int(baud)
