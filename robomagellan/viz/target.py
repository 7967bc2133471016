"""Where a recording goes (``--rerun off|spawn|save:FILE.rrd|connect[:URL]``), checked before the run starts.

Reading and checking a target needs no rerun at all, so ``run`` without
``--rerun`` never imports it.
"""

from __future__ import annotations

import os
import socket
import sys
from dataclasses import dataclass
from urllib.parse import urlsplit

from ..fileio import ConfigError, check_output_file

DEFAULT_CONNECT_URL = "rerun+http://127.0.0.1:9876/proxy"
_URL_SCHEMES = ("rerun", "rerun+http", "rerun+https")


class ViewerTargetError(ValueError):
    """A ``--rerun`` value that is not off, spawn, save:FILE.rrd or connect[:URL]; ``str()`` is one line."""


@dataclass(frozen=True)
class ViewerTarget:
    """Where the recording goes: ``off``, ``spawn``, ``save:FILE.rrd`` or ``connect[:URL]``."""

    kind: str
    where: str = ""

    @classmethod
    def parse(cls, text: str) -> ViewerTarget:
        """Read a ``--rerun`` value; raises :class:`ViewerTargetError` saying what is expected."""
        text = text.strip()
        if text == "off":
            return cls("off")
        if text == "spawn":
            return cls("spawn")
        if text == "connect":
            return cls("connect", DEFAULT_CONNECT_URL)
        kind, sep, where = text.partition(":")
        if sep and kind == "save":
            if not where.endswith(".rrd") or where == ".rrd":
                raise ViewerTargetError(f"--rerun save:{where}: a recording is a file ending in .rrd, "
                                        "e.g. save:run.rrd")
            return cls("save", where)
        if sep and kind == "connect":
            try:
                url = urlsplit(where)
                url.port  # noqa: B018 - raises ValueError for a port out of 0..65535 or not a number
            except ValueError as exc:
                raise ViewerTargetError(f"--rerun connect:{where}: {exc} (expected a viewer's URL such as "
                                        f"{DEFAULT_CONNECT_URL})") from None
            if url.scheme not in _URL_SCHEMES or not url.hostname:
                raise ViewerTargetError(f"--rerun connect:{where}: expected a viewer's URL such as "
                                        f"{DEFAULT_CONNECT_URL}")
            return cls("connect", where)
        raise ViewerTargetError(f"--rerun {text!r}: expected off, spawn, save:FILE.rrd or connect[:URL] "
                                f"(e.g. connect:{DEFAULT_CONNECT_URL})")

    @property
    def enabled(self) -> bool:
        return self.kind != "off"

    def check(self) -> None:
        """Raise :class:`ViewerTargetError` now if the recording cannot go where asked."""
        if self.kind == "save":
            try:
                check_output_file(self.where, "--rerun save:")
            except ConfigError as exc:
                raise ViewerTargetError(str(exc)) from None
        elif self.kind == "spawn":
            if sys.platform.startswith("linux") and not (os.environ.get("DISPLAY") or
                                                         os.environ.get("WAYLAND_DISPLAY")):
                raise ViewerTargetError("--rerun spawn: no display to open a viewer on (DISPLAY is not set); "
                                        "record with --rerun save:run.rrd and open it with: rerun run.rrd")
        elif self.kind == "connect":
            url = urlsplit(self.where)
            port = url.port or (443 if url.scheme == "rerun+https" else 9876)
            try:
                socket.create_connection((url.hostname, port), timeout=2.0).close()
            except OSError as exc:
                raise ViewerTargetError(f"--rerun connect:{self.where}: no rerun viewer answers there "
                                        f"({exc.strerror or exc}); start one with: rerun") from None
