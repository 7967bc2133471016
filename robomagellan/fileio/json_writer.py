"""The one JSON writer: strict JSON, written whole.

A report is read by other people's tools (``jq``, a browser, Python's
``json`` with ``parse_constant`` unset, this project's own strict reader),
and ``NaN`` or ``Infinity`` are not JSON: a number that is not finite is
written as ``null`` - what is unknown stays unknown, and the file stays
readable. The file is written through a temporary one renamed over it, so a
full disk leaves the old report (or none), never half of one.
"""

from __future__ import annotations

import json
import math
import os
from typing import Any

from .files import write_text_whole


def finite(data: Any) -> Any:
    """``data`` with every float that is not finite replaced by None (dicts, lists and tuples walked)."""
    if isinstance(data, float):
        return data if math.isfinite(data) else None
    if isinstance(data, dict):
        return {k: finite(v) for k, v in data.items()}
    if isinstance(data, (list, tuple)):
        return [finite(v) for v in data]
    return data


def to_json(data: Any, *, default: Any = None) -> str:
    """Strict JSON text of ``data`` (indented, UTF-8 as is, a newline at the end); non-finite numbers null."""
    return json.dumps(finite(data), indent=2, ensure_ascii=False, allow_nan=False, default=default) + "\n"


def write_json(path: str | os.PathLike[str], data: Any, *, default: Any = None) -> None:
    """:func:`to_json` written whole to ``path`` (raises OSError: the caller says what could not be written)."""
    write_text_whole(path, to_json(data, default=default))


__all__ = ["finite", "to_json", "write_json"]
