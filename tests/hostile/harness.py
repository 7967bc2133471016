"""Running one hostile input through the command line and judging what came back.

A :class:`Case` is a command line and the files it needs (bytes, text, or a
special file: a FIFO, a directory, a device), plus the exact outcome a user
must get: the exit status, and - for bad input - one line on stderr that
names the file, and the line and the field where there is one, and says
what is wrong. Nothing else may come out: no traceback, no control
character, no OpenCV chatter.

Most cases run in this process through ``robomagellan.cli.main`` (what
``python -m robomagellan`` runs, minus the interpreter's start): the
memory the case may take is bounded with ``RLIMIT_AS`` and its time with an
interval timer, so a case that would eat the machine or never end fails
here instead. A smaller set (``test_subprocess.py``) runs the real
``python -m robomagellan`` with the same limits, for what only a process
shows: the exit status of the interpreter, an uncaught traceback, memory.
"""

from __future__ import annotations

import contextlib
import io
import os
import re
import resource
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path

#: what one case may add to the process's address space (the cases that would decode a 20000 x 20000
#: image or expand an alias bomb need many GB)
MEMORY_BUDGET = 1536 << 20
#: what one case may take, in seconds (a refused input takes well under one)
TIME_LIMIT = 30.0

_CONTROL = re.compile(r"[\x00-\x08\x0b-\x1f\x7f\x80-\x9f\u202a-\u202e\u2066-\u2069]")


class Fifo:
    """A named pipe nobody writes to: reading it would block for ever."""


class Directory:
    """A directory where a file belongs."""


@dataclass(frozen=True)
class Link:
    """A symbolic link to ``target`` (relative to the case's folder, or absolute)."""

    target: str


@dataclass(frozen=True)
class Generated:
    """Content made by ``make(path)`` when the case runs (large files, images)."""

    make: Callable[[Path], None]


Content = bytes | str | Fifo | Directory | Link | Generated


@dataclass(frozen=True)
class Case:
    """One hostile input and the outcome it must have."""

    id: str
    argv: tuple[str, ...]
    files: Mapping[str, Content] = field(default_factory=dict)
    #: exit status
    status: int = 2
    #: the message's first line must contain each of these (the file, ``file:line``, ``field 'x'``, the why)
    says: tuple[str, ...] = ()
    #: how the message is laid out: "line" (one line), "diagnostics" (a behaviour file's compiler-style
    #: report), "any" (a command's normal output, for cases that must succeed)
    form: str = "line"


def prepare(case: Case, folder: Path) -> None:
    """Write the case's files into ``folder``."""
    for name, content in case.files.items():
        path = folder / name
        path.parent.mkdir(parents=True, exist_ok=True)
        if not isinstance(content, Generated) and (path.is_symlink() or path.is_file()):
            path.unlink()  # a valid file the case replaces (Generated content may edit it instead)
        if isinstance(content, bytes):
            path.write_bytes(content)
        elif isinstance(content, str):
            path.write_text(content, encoding="utf-8")
        elif isinstance(content, Fifo):
            os.mkfifo(path)
        elif isinstance(content, Directory):
            path.mkdir(exist_ok=True)
        elif isinstance(content, Link):
            os.symlink(content.target, path)
        else:
            content.make(path)


@dataclass
class Outcome:
    status: int | str
    stdout: str
    stderr: str
    seconds: float


class _OutOfTime(BaseException):
    """Raised in the case's own code by the interval timer (a BaseException: no ``except Exception`` eats it)."""


def _address_space() -> int:
    with open("/proc/self/status", encoding="ascii") as f:
        for line in f:
            if line.startswith("VmSize:"):
                return int(line.split()[1]) * 1024
    raise RuntimeError("no VmSize in /proc/self/status")


@contextlib.contextmanager
def bounded(seconds: float = TIME_LIMIT, memory: int = MEMORY_BUDGET) -> Iterator[None]:
    """Run the ``with`` block with at most ``memory`` more bytes of address space and ``seconds`` of time."""
    soft, hard = resource.getrlimit(resource.RLIMIT_AS)
    limit = _address_space() + memory
    if hard != resource.RLIM_INFINITY:
        limit = min(limit, hard)

    def out_of_time(signum, frame):  # noqa: ARG001
        raise _OutOfTime(f"still running after {seconds} s")

    previous = signal.signal(signal.SIGALRM, out_of_time)
    resource.setrlimit(resource.RLIMIT_AS, (limit, hard))
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
        resource.setrlimit(resource.RLIMIT_AS, (soft, hard))


def run_in_process(argv: tuple[str, ...], folder: Path) -> Outcome:
    """``python -m robomagellan ARGV`` in this process, in ``folder``, bounded; an escaping exception is
    recorded as the traceback the user would have seen."""
    import traceback

    from robomagellan import cli

    out, err = io.StringIO(), io.StringIO()
    started = time.perf_counter()
    cwd = os.getcwd()
    os.chdir(folder)
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                with bounded():
                    status: int | str = cli.main(list(argv))
            except SystemExit as stop:  # argparse
                status = stop.code if isinstance(stop.code, int) else 1
            except (Exception, _OutOfTime):  # noqa: BLE001 - what the user would see is the finding
                status = "traceback"
                err.write("Traceback (most recent call last):\n" + traceback.format_exc())
    finally:
        os.chdir(cwd)
    return Outcome(status, out.getvalue(), err.getvalue(), time.perf_counter() - started)


def run_in_subprocess(argv: tuple[str, ...], folder: Path, memory: int = MEMORY_BUDGET,
                      seconds: float = TIME_LIMIT) -> Outcome:
    """``python -m robomagellan ARGV`` as a process of its own, with ``memory`` bytes of address space."""
    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (memory, memory))

    env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in sys.path if p)}
    started = time.perf_counter()
    try:
        done = subprocess.run([sys.executable, "-m", "robomagellan", *argv], cwd=folder, capture_output=True,
                              text=True, timeout=seconds, preexec_fn=limit, env=env, stdin=subprocess.DEVNULL)
    except subprocess.TimeoutExpired as exc:
        return Outcome("timeout", exc.stdout or "", exc.stderr or "", seconds)
    return Outcome(done.returncode, done.stdout, done.stderr, time.perf_counter() - started)


def judge(case: Case, outcome: Outcome) -> list[str]:
    """What is wrong with ``outcome`` for ``case`` (empty: it is exactly what the user must get)."""
    problems = []
    err = outcome.stderr
    if outcome.status != case.status:
        problems.append(f"exit status {outcome.status!r}, expected {case.status}")
    if "Traceback" in err or "Traceback" in outcome.stdout:
        problems.append("a Python traceback")
    if "[ WARN" in err or "[ERROR" in err or "libpng" in err:
        problems.append("OpenCV's own messages on stderr")
    for stream, text in (("stderr", err), ("stdout", outcome.stdout)):
        if _CONTROL.search(text):
            problems.append(f"a control character on {stream}: {_CONTROL.search(text).group()!r}")
    # a behaviour's diagnostics go to stdout for 'check' (its report), to stderr for the other commands
    shown = err if err.strip() or case.form != "diagnostics" else outcome.stdout
    lines = [line for line in shown.splitlines() if line.strip()]
    if case.form == "line":
        if len(lines) != 1:
            problems.append(f"{len(lines)} lines on stderr, expected one")
    elif case.form == "diagnostics":
        if not lines or not re.match(r".+:\d+:\d+: (error|warning): ", lines[0]):
            problems.append("the first line is not 'file:line:column: error: ...'")
        elif not re.search(r": \d+ errors?", lines[-1]):
            problems.append("no closing 'file: N errors' line")
    first = lines[0] if lines else ""
    for fragment in case.says:
        if fragment not in first:
            problems.append(f"the message does not say {fragment!r}")
    return problems


def show(case: Case, outcome: Outcome) -> str:
    return (f"case {case.id}: {' '.join(case.argv)}\nstatus {outcome.status!r} in {outcome.seconds:.2f} s\n"
            f"--- stderr ---\n{outcome.stderr[-3000:]}\n--- stdout ---\n{outcome.stdout[-1000:]}")
