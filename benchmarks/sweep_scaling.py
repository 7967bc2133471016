"""A sweep on a Dask cluster against this machine's pool: runs per minute, and what the cluster costs a run.

The same jobs (one shipped course, seeds 0..N-1, ``robomagellan.fsm``)
six times, side by side in one go so that the shared machine's load falls
on all alike: this machine's pool with 1 and 2 runs at a time, the Dask
local cluster ``sweep`` uses without ``--scheduler`` (threads in this
process, 1 and 2), and a real Dask cluster on loopback - ``dask scheduler``
and ``dask worker`` processes, reached over TCP as a lab's machines would
be, the runs' files sent to them - with 1 and 2 workers of one thread; the
three take turns, round after round. Each
site's planner tables are built first (not timed), in a cache directory of
the benchmark's own. Per setting it prints the wall time, the runs per
minute, the time a run holds a core for (its slot), the run's own wall time
and the rest (starting its process; on the cluster also sending the job and
its files, scheduling, writing them on the worker, the row back); then the
clusters' overhead per run against the pool at the same parallelism: the
extra rest as a share of a run's slot. The runs' own speed swings with the
shared machine's load; the rest is what the cluster adds, so that is what
is compared (the wall-time difference, swings included, is printed too).

Then what each executor adds to a run by itself, with the run's own speed
taken out: the same executors, side by side, each doing ``--dispatch-runs``
runs of 0.5 simulated seconds one at a time (a run that is mostly its
process's start, the same on all three); the extra per run of a cluster over
the pool is its dispatch (scheduling, sending, the files, the row back), and
it is given as a share of the full run's slot measured above.

    python benchmarks/sweep_scaling.py [--seeds 4] [--rounds 2] [--course competition_field/default]

Goal (issue 21): the cluster's per-run overhead <= 5 % of a run's time.
"""

from __future__ import annotations

import argparse
import os
import shutil
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from robomagellan.mission.executors import DaskCluster, LocalPool  # noqa: E402
from robomagellan.mission.sweep import SweepJob, first_of_each_site  # noqa: E402

BEHAVIOUR = str(ROOT / "behaviours" / "robomagellan.fsm")
GOAL = 0.05


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def start_cluster(workers: int, env: dict) -> tuple[str, list[subprocess.Popen]]:
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, "env": env}
    processes = [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
                                   "--port", str(port), "--no-dashboard"], **quiet)]
    processes += [subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", address, "--nthreads", "1",
                                    "--no-dashboard"], **quiet) for _ in range(workers)]
    return address, processes


def wait_for_workers(address: str, workers: int) -> None:
    from distributed import Client

    with Client(address, timeout=30, set_as_default=False) as client:
        client.wait_for_workers(workers, timeout=60)


def timed(executor, jobs: list[SweepJob]) -> tuple[float, list[dict]]:
    """(wall seconds, rows in job order) of ``jobs`` on ``executor``, its sites' tables built first (untimed)."""
    executor.warm_up(first_of_each_site(jobs))
    started = time.perf_counter()
    for job in jobs:
        executor.submit(job)
    rows = [executor.next_finished()[1] for _ in jobs]
    return time.perf_counter() - started, sorted(rows, key=lambda r: r["seed"])


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seeds", type=int, default=4, help="runs per setting and round (default 4)")
    parser.add_argument("--rounds", type=int, default=2,
                        help="rounds, the pool and the cluster taking turns (default 2)")
    parser.add_argument("--course", default="competition_field/default", help="the course (default %(default)s)")
    parser.add_argument("--dispatch-runs", type=int, default=8,
                        help="0.5 s runs per executor and round for the dispatch figure (default 8)")
    args = parser.parse_args(argv)
    cache = tempfile.mkdtemp(prefix="robomagellan-bench-cache-")
    os.environ["ROBOMAGELLAN_CACHE"] = cache
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    jobs = [SweepJob(BEHAVIOUR, args.course, "bruce", s) for s in range(args.seeds)]
    walls: dict[tuple[str, int], float] = {}
    rows: dict[tuple[str, int], list[dict]] = {}
    short = [SweepJob(BEHAVIOUR, args.course, "bruce", s, time_limit=0.5) for s in range(args.dispatch_runs)]
    dispatch: dict[str, list[float]] = {}

    def measure(key: tuple[str, int], executor) -> None:
        wall, got = timed(executor, jobs)
        walls[key] = walls.get(key, 0.0) + wall
        rows.setdefault(key, []).extend(got)

    try:
        for at_a_time in (1, 2):
            address, processes = start_cluster(at_a_time, env)
            try:
                wait_for_workers(address, at_a_time)
                cluster = DaskCluster(address)
                local = DaskCluster.local(at_a_time)
                pool = LocalPool(at_a_time)
                try:
                    for _ in range(args.rounds):  # side by side: the machine's load falls on all alike
                        measure(("pool", at_a_time), pool)
                        measure(("local", at_a_time), local)
                        measure(("cluster", at_a_time), cluster)
                        if at_a_time == 1:
                            for where, executor in (("pool", pool), ("local", local), ("cluster", cluster)):
                                wall, _ = timed(executor, short)
                                dispatch.setdefault(where, []).append(wall / len(short))
                finally:
                    cluster.close()
                    local.close()
                    pool.close()
            finally:
                for p in processes[::-1]:
                    p.terminate()
                for p in processes:
                    p.wait(timeout=30)
    finally:
        shutil.rmtree(cache, ignore_errors=True)
    runs = args.seeds * args.rounds
    print(f"{BEHAVIOUR.rsplit('/', 1)[1]} on {args.course}, seeds 0..{args.seeds - 1} x {args.rounds} rounds per "
          f"setting, each run in a fresh process")
    head = (f"{'where':<26}{'at a time':>10}{'runs':>6}{'wall s':>9}{'runs/min':>10}{'slot s':>8}{'run s':>7}"
            f"{'rest s':>8}{'errors':>8}")
    print(head)
    print("-" * len(head))
    rest: dict[tuple[str, int], float] = {}
    slot: dict[tuple[str, int], float] = {}
    names = {"pool": "this machine's pool", "local": "Dask local cluster"}
    for key in [(where, n) for n in (1, 2) for where in ("pool", "local", "cluster")]:
        where, n = key
        name = names.get(where) or f"Dask cluster, {n} worker{'s' * (n > 1)}"
        ran = [r for r in rows[key] if r["result"] != "error"]
        slot[key] = walls[key] * n / runs  # wall time a run holds a core for
        run_s = statistics.fmean(r["wall_time_s"] for r in ran)  # the run itself, in its process
        rest[key] = slot[key] - run_s  # starting its process, and for the cluster sending it and its row
        print(f"{name:<26}{n:>10}{runs:>6}{walls[key]:>9.1f}{60 * runs / walls[key]:>10.1f}{slot[key]:>8.2f}"
              f"{run_s:>7.2f}{rest[key]:>8.2f}{runs - len(ran):>8}")
    print("(slot: wall x at a time / runs; run: the run's own wall time; rest: slot - run, the process start and, "
          "on the cluster, the sending)")
    reference = [r["fingerprint"] for r in rows[("pool", 1)]]
    same = all([r["fingerprint"] for r in got] == reference for got in rows.values())
    print(f"\nthe same runs everywhere (fingerprints): {'yes' if same else 'NO'}")
    for where, name in (("local", "local cluster"), ("cluster", "TCP cluster")):
        for n in (1, 2):
            extra = rest[(where, n)] - rest[("pool", n)]
            share = extra / slot[("pool", n)]
            whole = walls[(where, n)] / walls[("pool", n)]
            print(f"{name} overhead per run, {n} at a time: {extra:+.2f} s of a {slot[('pool', n)]:.2f} s run = "
                  f"{share:+.1%} (goal <= {GOAL:.0%}: {'met' if share <= GOAL else 'NOT met'}); wall time against "
                  f"the pool's, run speeds included: x{whole:.3f}")
    print(f"\nwhat an executor adds to a run, its speed taken out: {args.dispatch_runs} runs of 0.5 simulated s "
          f"each, one at a time, x {args.rounds} rounds (the process start is the same everywhere)")
    base = statistics.median(dispatch["pool"])
    for where, name in (("pool", "this machine's pool"), ("local", "Dask local cluster"), ("cluster", "TCP cluster")):
        per = statistics.median(dispatch[where])
        extra = per - base
        line = f"  {name:<22} {per:6.2f} s a run"
        if where != "pool":
            share = extra / slot[("pool", 1)]
            line += (f"  {extra:+.2f} s over the pool = {share:+.1%} of a {slot[('pool', 1)]:.2f} s run "
                     f"(goal <= {GOAL:.0%}: {'met' if share <= GOAL else 'NOT met'}); x{per / base:.3f} the pool's")
        print(line)
    speedup = [walls[(where, 1)] / walls[(where, 2)] for where in ("pool", "local", "cluster")]
    print(f"2 against 1 at a time: pool x{speedup[0]:.2f}, local cluster x{speedup[1]:.2f}, TCP cluster "
          f"x{speedup[2]:.2f} (2 cores, shared)")


if __name__ == "__main__":
    main()
