"""One run of a sweep in a fresh process of its own, on this machine or on a cluster's worker.

Why a process per run: its peak memory is its own (the report's figure is
the run's, not the largest of a worker's life), nothing of one run leaks
into the next, and a run that takes its process down - a segfault in a
native library, the kernel's out-of-memory killer - loses that process
only: the run is started again (:data:`ATTEMPTS` times at most, then it is
an error row), the sweep goes on. The job goes to the process and its row
comes back as pickles in a folder of the run's own; the process stops by
itself when the one that started it is gone.
"""

from __future__ import annotations

import os
import pickle
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from .sweep import SweepJob, run_job

#: times a run is started before its process dying under it makes it an error row
ATTEMPTS = 3


def lost_row(job: SweepJob, attempts: int, why: str) -> dict[str, Any]:
    """The row of a run whose process died under it every time it was started."""
    return {"behaviour": job.behaviour, "parameters": job.parameters, "version": job.version,
            "course": job.course, "seed": job.seed, "result": "error",
            "error": f"lost {attempts} times ({why}); repeat it alone with the command below", "traceback": ""}


class RunProcess:
    """``job`` running in a new process; ``names`` maps paths in its report to what the row should say."""

    def __init__(self, job: SweepJob, names: Sequence[tuple[str, str]] = (), folder: Path | None = None) -> None:
        self.job = job
        self.names = tuple(names)
        self.attempt = 0
        self._folder = folder
        self._own_folder = folder is None
        self._process: subprocess.Popen | None = None
        self._start()

    def _start(self) -> None:
        if self._folder is None:
            self._folder = Path(tempfile.mkdtemp(prefix="robomagellan-run-"))
        self.attempt += 1
        (self._folder / "row.pickle").unlink(missing_ok=True)
        (self._folder / "job.pickle").write_bytes(pickle.dumps((self.job, self.names)))
        # stderr to a file: a pipe nobody reads while the run goes on would stop a chatty run when full
        with open(self._folder / "stderr.txt", "wb") as stderr:
            self._process = subprocess.Popen([sys.executable, "-m", __name__, str(self._folder)],
                                             stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=stderr)

    def poll(self) -> dict[str, Any] | None:
        """The row once the run is over (None while it runs); a process that died is started again."""
        assert self._process is not None and self._folder is not None
        if self._process.poll() is None:
            return None
        result = self._folder / "row.pickle"
        if result.is_file():
            row = pickle.loads(result.read_bytes())
        else:
            code = self._process.returncode
            why = f"its process died of signal {-code}" if code < 0 else f"its process ended with status {code}"
            if self.attempt < ATTEMPTS:
                self._start()
                return None
            stderr = (self._folder / "stderr.txt").read_text(encoding="utf-8", errors="replace")
            tail = " / ".join(stderr.strip().splitlines()[-2:])
            row = lost_row(self.job, self.attempt, why + (f": {tail}" if tail else ""))
        self.cleanup()
        return row

    def wait(self) -> dict[str, Any]:
        while (row := self.poll()) is None:
            time.sleep(0.05)
        return row

    def kill(self) -> None:
        if self._process is not None and self._process.poll() is None:
            self._process.kill()
            self._process.wait()
        self.cleanup()

    def cleanup(self) -> None:
        if self._own_folder and self._folder is not None:
            shutil.rmtree(self._folder, ignore_errors=True)
            self._folder = None
        else:
            for name in ("job.pickle", "row.pickle", "stderr.txt"):
                (self._folder / name).unlink(missing_ok=True)  # type: ignore[operator]


def _renamed(value: Any, names: Sequence[tuple[str, str]]) -> Any:
    """``value`` with every path in ``names`` replaced by what the row should say."""
    if isinstance(value, str):
        for local, name in names:
            value = value.replace(local, name)
        return value
    if isinstance(value, dict):
        return {k: _renamed(v, names) for k, v in value.items()}
    if isinstance(value, list):
        return [_renamed(v, names) for v in value]
    return value


def _die_with_parent() -> None:
    """Stop when the process that started this one is gone (killed, its machine lost): nobody would read it."""
    parent = os.getppid()

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, name="parent-watch", daemon=True).start()


def _main(folder: str) -> None:
    _die_with_parent()
    job, names = pickle.loads((Path(folder) / "job.pickle").read_bytes())
    names = tuple(sorted(names, key=lambda pair: -len(pair[0])))  # a path that contains another: replaced whole
    row = run_job(job, rename=(lambda report: _renamed(report, names)) if names else (lambda report: report))
    (Path(folder) / "row.pickle").write_bytes(pickle.dumps(row))


if __name__ == "__main__":
    _main(sys.argv[1])
