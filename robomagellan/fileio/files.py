"""Opening the user's files: regular files only, bounded in size, errors that name the file.

Every reader of a user's file - a behaviour, a map and its image, a course,
a robot profile, a parameter file, a queries file, a recording - opens it
here, so the same rules hold for all of them: a named pipe, a device or a
directory given where a file belongs is refused at once (reading a FIFO
would block for ever; reading ``/dev/zero`` would never end), a file too
large for what it is meant to be is refused before it is read, and every
problem is one :class:`ConfigError` line, with control characters escaped
so that a hostile name cannot rewrite the user's terminal.

The checks are made on the open descriptor (``fstat``), not only on the
name, so a file swapped for a FIFO between a check and the read (``run
--watch`` polls a file that anyone may replace) is still refused.
"""

from __future__ import annotations

import os
import stat
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO

#: a hand-written text file (behaviour, YAML, JSON): a thousand times the largest shipped one
MAX_TEXT_BYTES = 4 * 1024 * 1024

_BIDI_CONTROLS = frozenset("\u202a\u202b\u202c\u202d\u202e\u2066\u2067\u2068\u2069")


def printable(text: str) -> str:
    """``text`` safe to print on one terminal line: control and bidi characters written as escapes.

    A newline in a file name or a YAML key would break the one-line message;
    an escape sequence (``\\x1b[2J``) would clear the screen; a right-to-left
    override would show the user other text than the file holds.
    """
    if text.isprintable() and not _BIDI_CONTROLS.intersection(text):
        return text
    out = []
    for ch in text:
        if ch.isprintable() and ch not in _BIDI_CONTROLS:
            out.append(ch)
        elif ch in "\t\n\r":
            out.append({"\t": "\\t", "\n": "\\n", "\r": "\\r"}[ch])
        elif ord(ch) < 0x100:
            out.append(f"\\x{ord(ch):02x}")
        else:
            out.append(f"\\u{ord(ch):04x}" if ord(ch) < 0x10000 else f"\\U{ord(ch):08x}")
    return "".join(out)


class ConfigError(ValueError):
    """A user's file is missing, unreadable, or has a bad field; ``str()`` is one printable line."""

    def __init__(self, path: str | Path, message: str, *, field_name: str | None = None, line: int | None = None):
        self.path = str(path)
        self.field_name = field_name
        self.line = line
        self.detail = message
        where = self.path + (f":{line}" if line else "")
        what = f"field '{field_name}': " if field_name else ""
        super().__init__(printable(f"{where}: {what}{message}"))


def _kind(mode: int) -> str | None:
    """What a non-regular file is, in words (None for a regular file)."""
    if stat.S_ISREG(mode):
        return None
    if stat.S_ISDIR(mode):
        return "a directory"
    if stat.S_ISFIFO(mode):
        return "a named pipe (FIFO)"
    if stat.S_ISCHR(mode):
        return "a character device"
    if stat.S_ISBLK(mode):
        return "a block device"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a file"


def _refuse(path: str, what: str, mode: int) -> ConfigError:
    kind = _kind(mode)
    if kind == "a directory":
        return ConfigError(path, f"is a directory, not a {what}")
    return ConfigError(path, f"{what} is not a regular file ({kind}): give the file itself")


def check_regular_file(path: str | os.PathLike[str], what: str = "file") -> Path:
    """``path`` as a Path if it names a regular file (after symlinks); else a :class:`ConfigError`.

    For the libraries that open a file by its name themselves (rerun's
    reader, OpenCV's video reader); our own readers use :func:`read_bytes`.
    """
    shown = os.fspath(path)
    try:
        mode = os.stat(shown).st_mode
    except FileNotFoundError:
        raise ConfigError(shown, f"{what} not found") from None
    except OSError as exc:
        raise ConfigError(shown, f"{what} cannot be read: {exc.strerror or exc}") from None
    if not stat.S_ISREG(mode):
        raise _refuse(shown, what, mode)
    return Path(shown)


def read_bytes(path: str | os.PathLike[str], what: str = "file", limit: int = MAX_TEXT_BYTES) -> bytes:
    """The bytes of the regular file ``path``, at most ``limit`` of them; else a :class:`ConfigError`."""
    shown = os.fspath(path)
    check_regular_file(shown, what)  # before opening: opening a serial device resets the board behind it
    try:
        # O_NONBLOCK: should the name have become a FIFO since, opening it does not wait for a writer
        fd = os.open(shown, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except FileNotFoundError:
        raise ConfigError(shown, f"{what} not found") from None
    except PermissionError:
        raise ConfigError(shown, f"{what} cannot be read: permission denied") from None
    except OSError as exc:
        raise ConfigError(shown, f"{what} cannot be read: {exc.strerror or exc}") from None
    with os.fdopen(fd, "rb") as f:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            raise _refuse(shown, what, info.st_mode)
        if info.st_size > limit:
            raise ConfigError(shown, f"is too large for a {what} ({_size(info.st_size)}; the limit is "
                                     f"{_size(limit)})")
        os.set_blocking(fd, True)
        try:
            data = f.read(limit + 1)
        except OSError as exc:
            raise ConfigError(shown, f"{what} cannot be read: {exc.strerror or exc}") from None
    if len(data) > limit:  # grew while being read
        raise ConfigError(shown, f"is too large for a {what} (the limit is {_size(limit)})")
    return data


def read_text(path: str | os.PathLike[str], what: str = "file", limit: int = MAX_TEXT_BYTES) -> str:
    """The UTF-8 text of ``path`` (a BOM dropped); any problem is a :class:`ConfigError`."""
    data = read_bytes(path, what, limit)
    if data.startswith(b"\xef\xbb\xbf"):
        data = data[3:]
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        raise ConfigError(path, f"is not UTF-8 text (byte 0x{data[exc.start]:02x} at byte {exc.start}); "
                                "save it as UTF-8", line=line) from None


def _size(n: int) -> str:
    return f"{n / 1e6:.1f} MB" if n >= 100_000 else f"{n} bytes"


def check_output_file(path: str | os.PathLike[str], option: str,
                      inputs: tuple[str | os.PathLike[str] | None, ...] = ()) -> None:
    """Refuse, before anything runs, an output path that cannot take a file (raises :class:`ConfigError`).

    ``option`` is how the user gave it (``--report``). A directory, a FIFO
    or a device (writing would block or go nowhere), a missing or
    read-only folder, and one of the run's own ``inputs`` (``--report
    my.fsm`` would overwrite the behaviour) are refused; a file that can
    be created is created and removed again, since permissions do not tell
    everything (root, read-only file systems).
    """
    shown = os.fspath(path)
    where = f"{option}{shown}" if option.endswith(":") else f"{option} {shown}"
    target = Path(shown)
    for given in inputs:
        if given is not None and _same_file(target, Path(given)):
            raise ConfigError(where, f"is one of the run's inputs ({os.fspath(given)}): give another file name")
    try:
        mode = os.stat(shown).st_mode
    except FileNotFoundError:
        mode = None
    except OSError as exc:
        raise ConfigError(where, f"cannot be written: {exc.strerror or exc}") from None
    if mode is not None and stat.S_ISDIR(mode):
        raise ConfigError(where, "is a directory; give a file name such as report.json")
    if mode is not None and not stat.S_ISREG(mode):
        raise ConfigError(where, f"is {_kind(mode)}, not a file: give a file name")
    parent = os.path.dirname(os.path.abspath(shown))
    if not os.path.isdir(parent):
        raise ConfigError(where, f"folder {parent} does not exist")
    existed = mode is not None
    try:
        with open(shown, "a", encoding="utf-8"):
            pass
    except OSError as exc:
        raise ConfigError(where, f"not writable ({exc.strerror or exc})") from None
    if not existed:
        os.remove(shown)


def _same_file(a: Path, b: Path) -> bool:
    try:
        return a.exists() and b.exists() and os.path.samefile(a, b)
    except OSError:
        return False


def write_whole(path: str | os.PathLike[str], write: Callable[[BinaryIO], None]) -> None:
    """``write(f)`` into a temporary file beside ``path``, then renamed over it: never half a file.

    A reader never sees a file half written, and a full disk or a vanished
    folder leaves the old file (or none) and raises OSError - the caller
    says where it went wrong. The file gets the mode a plain ``open`` would
    give it (``mkstemp``'s is private to its owner).
    """
    target = Path(path)
    fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp")
    try:
        os.fchmod(fd, 0o666 & ~_umask())
        with os.fdopen(fd, "wb") as f:
            write(f)
        os.replace(tmp, target)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def write_text_whole(path: str | os.PathLike[str], text: str) -> None:
    """:func:`write_whole` for UTF-8 text (a report, a summary)."""
    write_whole(path, lambda f: f.write(text.encode("utf-8")))


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask
