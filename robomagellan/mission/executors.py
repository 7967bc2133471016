"""Where a sweep's runs happen: this machine's cores, or a Dask cluster of a lab's machines.

Both give the same rows for the same jobs - a run is a pure function of its
behaviour, course, robot, parameters and seed - and both do each run in a
fresh process of its own, so its peak memory is its own and nothing of one
run leaks into the next. A sweep and a tune's trials only submit runs and
take the rows back as they finish (:class:`RunExecutor`); which one does the
work is chosen once, on the command line (``--scheduler``).

- :class:`DaskCluster`: a Dask scheduler (``dask scheduler`` on one machine,
  ``dask worker tcp://HOST:8786`` on each of the others). The runs' files
  travel with them (``sent_files.py``): the workers need the project
  installed, not the team's files. ``distributed`` is imported here only:
  the robot's run never loads it. Without ``--scheduler`` a sweep runs on a
  Dask *local* cluster of this machine's cores (:meth:`DaskCluster.local`:
  a scheduler and one worker of ``--jobs`` threads in the sweep's own
  process, each run still in a fresh process of its own, its files read
  where they are): the same scheduling, progress and retries as on a lab's
  cluster, with the same rows.
- :class:`LocalPool`: processes on this machine, as many at a time as asked,
  with nothing beyond the project: where ``distributed`` is not installed
  (the robot's own computer, a base install), the sweep runs on it.

What the cluster costs a run is kept small by construction: a site's files
are sent to each worker once (``Client.scatter``) and written there once
(``sent_files.FileSet``), not with every run: they are a task's result
(``_files``) that runs depend on, so a worker lost with them makes the
scheduler compute them again rather than lose the runs. A run's task is then its job
and a few names, and its row the one message back; the jobs go to the
scheduler together (the client batches them).

A process that dies under a run - the kernel's out-of-memory killer, a
worker machine switched off - costs that run a retry (Dask's scheduler
reschedules it, the local pool starts it again), never the sweep; a run
lost ``run_process.ATTEMPTS`` times is an error row.
"""

from __future__ import annotations

import hashlib
import logging
import time
import uuid
from collections import deque
from collections.abc import Callable, Hashable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any, Protocol

from .run_process import ATTEMPTS, RunProcess, lost_row
from .sweep import SweepJob

#: how often the local pool looks for a finished run (s): a run takes seconds
POLL_S = 0.05
#: simulated seconds of the short run that builds a site's planner tables before the sweep's runs
WARM_UP_S = 5.0


class ClusterError(Exception):
    """The cluster cannot be used (unreachable, no workers, another version); ``str()`` is what to print."""


class RunExecutor(Protocol):
    """Runs jobs somewhere and gives their rows back as they finish."""

    #: runs at a time
    capacity: int

    def describe(self) -> str:
        """One line: where the runs happen."""

    def warm_up(self, jobs: Sequence[SweepJob]) -> list[dict[str, Any]]:
        """Build each job's site's planner tables where the runs will happen (one job per site); rows with
        ``site`` and ``wall`` seconds."""

    def submit(self, job: SweepJob, tag: Hashable = None) -> None:
        """Start ``job`` (``tag`` comes back with its row)."""

    def pending(self) -> int:
        """Jobs submitted whose rows have not been taken yet."""

    def next_finished(self) -> tuple[Hashable, dict[str, Any]]:
        """(tag, row) of the next run to finish; blocks until one does."""

    def close(self) -> None:
        """Stop what still runs and let go of the processes or the cluster."""


def site_of(job: SweepJob) -> str:
    from ..sim.course import load_course

    return load_course(job.course).site.name


def warm_up_job(job: SweepJob) -> SweepJob:
    """The short first run on ``job``'s site (the planner builds the site's tables and keeps them)."""
    return replace(job, time_limit=WARM_UP_S)


# This machine ------------------------------------------------------------------------------


class LocalPool:
    """This machine's cores: each run in a fresh process, ``capacity`` at a time, the others queued."""

    def __init__(self, capacity: int) -> None:
        self.capacity = max(1, capacity)
        self._queue: deque[tuple[SweepJob, Hashable]] = deque()
        self._running: list[tuple[RunProcess, Hashable]] = []
        self._warm: set[str] = set()

    def describe(self) -> str:
        return f"this machine, {self.capacity} runs at a time"

    def warm_up(self, jobs: Sequence[SweepJob]) -> list[dict[str, Any]]:
        started = time.perf_counter()
        for job in jobs:
            if site_of(job) not in self._warm:
                self._warm.add(site_of(job))
                self.submit(warm_up_job(job), ("warm-up", site_of(job)))
        rows = []
        while self.pending():
            (_, site), row = self.next_finished()
            rows.append({**row, "site": site, "wall": time.perf_counter() - started})
        return rows

    def submit(self, job: SweepJob, tag: Hashable = None) -> None:
        self._queue.append((job, tag))
        self._fill()

    def _fill(self) -> None:
        while self._queue and len(self._running) < self.capacity:
            job, tag = self._queue.popleft()
            self._running.append((RunProcess(job), tag))

    def pending(self) -> int:
        return len(self._queue) + len(self._running)

    def next_finished(self) -> tuple[Hashable, dict[str, Any]]:
        while True:
            for k, (process, tag) in enumerate(self._running):
                row = process.poll()
                if row is not None:
                    del self._running[k]
                    self._fill()
                    return tag, row
            time.sleep(POLL_S)

    def close(self) -> None:
        for process, _ in self._running:
            process.kill()
        self._running.clear()
        self._queue.clear()


# A Dask cluster -------------------------------------------------------------------------------


def source_digest() -> str:
    """A digest of the installed robomagellan's code and data: two machines with the same make the same runs."""
    root = Path(__file__).resolve().parents[1]
    h = hashlib.sha256()
    for path in sorted(p for p in root.rglob("*") if p.is_file() and p.suffix in (".py", ".lark", ".yaml")):
        h.update(str(path.relative_to(root)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


def _run_sent(job: SweepJob, sent: Any, files: Any) -> dict[str, Any]:
    from .sent_files import run_sent

    return run_sent(job, sent, files)


def _files(files: Any) -> Any:
    """A site's files as a task's result: fetched once by each worker that needs them, computed again (not
    lost) if the worker holding them dies."""
    return files


def _run_here(job: SweepJob) -> dict[str, Any]:
    """A run of the local cluster: this machine's files, a fresh process (as the pool does it)."""
    return RunProcess(job).wait()


class DaskCluster:
    """Runs sent to the Dask scheduler at ``address``; its workers do them (one run per worker thread)."""

    def __init__(self, address: str, *, connect_timeout: float = 5.0, join_timeout: float = 60.0,
                 say: Callable[[str], None] = lambda line: None) -> None:
        Client = _distributed().Client
        self.address = address
        #: the files travel with the runs (a lab's cluster); not on a local cluster, which has this disk
        self.sends_files = True
        self._local_cluster: Any = None
        try:
            self._client = Client(address, timeout=connect_timeout, set_as_default=False)
        except (OSError, TimeoutError, ValueError) as exc:
            detail = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise ClusterError(f"--scheduler {address}: no Dask scheduler answers there ({detail}); start one with "
                               f"'dask scheduler' on that machine, or check the address") from None
        try:
            if not self._client.scheduler_info()["workers"]:
                say(f"waiting for a worker to join {address} (start one with: dask worker {address})")
                try:
                    self._client.wait_for_workers(1, timeout=join_timeout)
                except TimeoutError:
                    raise ClusterError(f"--scheduler {address}: no worker joined in {join_timeout:.0f} s; start "
                                       f"them with 'dask worker {address}' on each machine") from None
            self._check_versions()
        except BaseException:
            self._client.close()
            raise
        self._start()

    @classmethod
    def local(cls, workers: int) -> DaskCluster:
        """A Dask local cluster of this machine: a scheduler and one worker of ``workers`` threads, in this process.

        Threads, not worker processes: a thread only waits for its run's own
        process (``run_process.py``), so no process stands between the two,
        and the cluster starts in a fraction of a second.
        """
        distributed = _distributed()
        self = cls.__new__(cls)
        self._local_cluster = distributed.LocalCluster(
            n_workers=1, threads_per_worker=max(1, workers), processes=False, dashboard_address=":0",
            silence_logs=logging.ERROR)
        self.address = self._local_cluster.scheduler_address
        self.sends_files = False
        self._client = distributed.Client(self._local_cluster, set_as_default=False)
        self._start()
        return self

    def _start(self) -> None:
        from distributed import as_completed

        self._as_completed = as_completed(loop=self._client.loop)
        self._pending: dict[Any, tuple[SweepJob, Hashable]] = {}
        self._packed: dict[SweepJob, Any] = {}
        #: each site's files on the cluster, sent once (by the files' digest): their task's future
        self._scattered: dict[str, Any] = {}
        self._warm: set[tuple[str, str]] = set()

    def _check_versions(self) -> None:
        here = source_digest()
        try:
            theirs = self._client.run(source_digest)
        except Exception as exc:  # the worker could not even load the function: no robomagellan there
            raise ClusterError(f"--scheduler {self.address}: a worker cannot run robomagellan ({type(exc).__name__}: "
                               f"{exc}); install the project on every worker: pip install 'robomagellan[cluster]'"
                               ) from None
        other = sorted(worker for worker, digest in theirs.items() if digest != here)
        if other:
            raise ClusterError(f"--scheduler {self.address}: worker {other[0]} runs another version of robomagellan "
                               f"(its code digest differs from this machine's {here}); install the same version "
                               f"on every worker" + (f" ({len(other)} differ)" if len(other) > 1 else ""))

    @property
    def capacity(self) -> int:
        return max(1, sum(w["nthreads"] for w in self._client.scheduler_info()["workers"].values()))

    def describe(self) -> str:
        if self._local_cluster is not None:
            return f"a Dask local cluster of this machine, {self.capacity} runs at a time"
        workers = self._client.scheduler_info()["workers"]
        hosts = len({w["host"] for w in workers.values()})
        return (f"Dask cluster {self.address}: {len(workers)} workers on {hosts} machine{'s' * (hosts != 1)}, "
                f"{self.capacity} runs at a time")

    def check(self, jobs: Sequence[SweepJob]) -> None:
        """Read every file the jobs need now (raises ClusterError for one that cannot be sent)."""
        from .sent_files import NotSendable

        for job in jobs:
            try:
                self._sent(job)
            except NotSendable as exc:
                raise ClusterError(str(exc)) from None

    def _sent(self, job: SweepJob) -> Any:
        from .sent_files import pack

        key = replace(job, seed=0, time_limit=None)  # what the files depend on
        if key not in self._packed:
            self._packed[key] = pack(job)
        return replace(self._packed[key], job=replace(self._packed[key].job, seed=job.seed,
                                                        time_limit=job.time_limit))

    def _task(self, job: SweepJob) -> tuple[Callable[..., dict[str, Any]], tuple[Any, ...]]:
        """What a worker is sent for ``job``: on a local cluster the job; else the job, its names, and its
        files as a future (scattered once per site: each worker fetches them once and keeps them)."""
        if not self.sends_files:
            return _run_here, (job,)
        sent = self._sent(job)
        files = self._scattered.get(sent.files.digest)
        if files is None:
            files = self._scattered[sent.files.digest] = self._client.submit(
                _files, sent.files, pure=False, key=f"files-{sent.files.digest[:12]}-{uuid.uuid4().hex[:8]}")
        return _run_sent, (job, replace(sent, files=None), files)

    def warm_up(self, jobs: Sequence[SweepJob]) -> list[dict[str, Any]]:
        """Once per site and machine: the workers of one machine share its planner cache."""
        workers = self._client.scheduler_info()["workers"]
        one_per_host = {w["host"]: address for address, w in sorted(workers.items())}
        from distributed import as_completed

        started = time.perf_counter()
        futures = {}
        for job in jobs:
            short = warm_up_job(job)
            for host, worker in one_per_host.items():
                if (site_of(job), host) in self._warm:
                    continue
                self._warm.add((site_of(job), host))
                task, args = self._task(short)
                future = self._client.submit(task, *args, workers=[worker], allow_other_workers=True, pure=False)
                futures[future] = (short, site_of(job), host)
        rows = []
        for future in as_completed(list(futures), loop=self._client.loop):
            job, site, host = futures[future]
            rows.append({**self._row(future, job), "site": site if len(one_per_host) == 1 else f"{site} on {host}",
                         "wall": time.perf_counter() - started})
        return rows

    def submit(self, job: SweepJob, tag: Hashable = None) -> None:
        task, args = self._task(job)
        future = self._client.submit(task, *args, pure=False, retries=ATTEMPTS - 1,
                                     key=f"run-{Path(job.course).name}-seed{job.seed}-{uuid.uuid4().hex[:8]}")
        self._pending[future] = (job, tag)
        self._as_completed.add(future)

    def pending(self) -> int:
        return len(self._pending)

    def next_finished(self) -> tuple[Hashable, dict[str, Any]]:
        future = next(self._as_completed)
        job, tag = self._pending.pop(future)
        return tag, self._row(future, job)

    def _row(self, future: Any, job: SweepJob) -> dict[str, Any]:
        from distributed import KilledWorker

        try:
            return future.result()
        except KilledWorker:
            return lost_row(job, ATTEMPTS, "the workers running it died")
        except Exception as exc:  # the task itself failed on every try (its folder could not be written...)
            return {**lost_row(job, ATTEMPTS, f"{type(exc).__name__}: {exc}"), "error": f"{type(exc).__name__}: {exc}"}
        finally:
            future.release()

    def close(self) -> None:
        if self._pending:
            self._client.cancel(list(self._pending))
            self._pending.clear()
        self._scattered.clear()
        self._client.close()
        if self._local_cluster is not None:
            self._local_cluster.close()


def _distributed() -> Any:
    try:
        import distributed
    except ImportError:
        raise ClusterError("--scheduler needs Dask's distributed, which is not installed: "
                           "pip install 'robomagellan[cluster]'") from None
    logging.getLogger("distributed").setLevel(logging.ERROR)  # a lost worker is our row, not its warning
    return distributed


def has_dask() -> bool:
    """Whether Dask's distributed is installed (the ``cluster`` extra)."""
    import importlib.util

    return importlib.util.find_spec("distributed") is not None


def open_executor(scheduler: str | None, at_a_time: int | None, jobs: Sequence[SweepJob],
                  say: Callable[[str], None] = lambda line: None) -> RunExecutor:
    """A Dask local cluster of this machine (``at_a_time`` runs, default :func:`~.sweep.default_jobs`; this
    machine's pool where Dask is not installed), or the Dask cluster at ``scheduler``, checked for ``jobs``
    (raises ClusterError before any run)."""
    if scheduler is None:
        from .sweep import default_jobs

        runs = at_a_time or default_jobs()
        return DaskCluster.local(runs) if has_dask() else LocalPool(runs)
    if at_a_time is not None:
        raise ClusterError("--jobs sets the runs at a time on this machine; on a cluster each worker's threads do "
                           "(dask worker --nthreads N): give --jobs or --scheduler, not both")
    cluster = DaskCluster(scheduler, say=say)
    try:
        cluster.check(jobs)
    except BaseException:
        cluster.close()
        raise
    return cluster
