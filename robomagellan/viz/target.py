"""Where a recording goes (``--rerun off|spawn|save:FILE.rrd|connect[:URL]``), checked before the run starts.

Reading and checking a target needs no rerun at all, so ``run`` without
``--rerun`` never imports it.
"""

from __future__ import annotations

import os
import socket
import sys
from dataclasses import dataclass
from pathlib import Path
from urllib.parse import urlsplit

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
            scheme = urlsplit(where).scheme
            if scheme not in _URL_SCHEMES or not urlsplit(where).hostname:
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
            path = Path(self.where)
            if path.is_dir():
                raise ViewerTargetError(f"--rerun save:{self.where}: is a directory; give a file such as run.rrd")
            folder = path.absolute().parent
            if not folder.is_dir():
                raise ViewerTargetError(f"--rerun save:{self.where}: folder {folder} does not exist")
            if not _writable(path):
                raise ViewerTargetError(f"--rerun save:{self.where}: not writable")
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


def _writable(path: Path) -> bool:
    if path.exists():
        return os.access(path, os.W_OK)
    return os.access(path.absolute().parent, os.W_OK)
