"""Sweeps on a Dask cluster: the runs it makes are the runs this machine makes, a lost worker loses no run.

The cluster is a real one on loopback - a scheduler and two worker
processes under their nannies (``LocalCluster``), reached over TCP as
``dask scheduler`` / ``dask worker`` machines would be.
"""

from __future__ import annotations

import json
import os
import pickle
import shutil
import signal
import socket
from pathlib import Path

import pytest

from robomagellan.cli import main
from robomagellan.mission.executors import DaskCluster, LocalPool
from robomagellan.mission.report import MACHINE_DEPENDENT
from robomagellan.mission.sent_files import FileSet, pack, run_sent
from robomagellan.mission.sweep import SweepJob, run_job, sweep

ROOT = Path(__file__).resolve().parents[2]
SINGLE = str(ROOT / "behaviours" / "robomagellan.fsm")
COURSE = "competition_field/fine_approach"


def same_run(row: dict) -> dict:
    """A row without what depends on the machine's speed and memory."""
    return {k: v for k, v in row.items() if k not in MACHINE_DEPENDENT}


@pytest.fixture(scope="module")
def cluster():
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None, silence_logs=50) as local:
        yield local


def test_the_same_sweep_gives_the_same_runs_on_this_machine_and_on_the_cluster(cluster, tmp_path, capsys):
    params = tmp_path / "fast.yaml"
    params.write_text("trajectory:\n  max_speed: 1.2\napproach:\n  touch_speed: 0.4\n", encoding="utf-8")
    args = ["sweep", SINGLE, "--course", "fine_approach", "--seeds", "2", "--params", str(params)]
    here, there = tmp_path / "here.json", tmp_path / "there.json"
    assert main([*args, "--jobs", "2", "--report", str(here)]) == 0
    assert "runs on a Dask local cluster of this machine, 2 runs at a time" in capsys.readouterr().err
    assert main([*args, "--scheduler", cluster.scheduler_address, "--report", str(there)]) == 0
    local, remote = (json.loads(p.read_text())["runs"] for p in (here, there))
    assert [same_run(r) for r in remote] == [same_run(r) for r in local]
    # and this machine's plain processes (a base install without Dask) make them too
    jobs = [SweepJob(SINGLE, COURSE, "bruce", seed, parameters=str(params)) for seed in range(2)]
    pooled = sweep(jobs, LocalPool(2), lambda row: None)
    assert [r["fingerprint"] for r in pooled] == [r["fingerprint"] for r in local]
    assert [r["seed"] for r in remote] == [0, 1] and all(r["result"] == "finished" for r in remote)
    assert len({r["fingerprint"] for r in remote}) == 2  # two seeds, two runs: the digest tells them apart


def test_a_sites_files_go_to_the_cluster_once_and_a_run_is_sent_as_its_job(cluster):
    from distributed import Future

    executor = DaskCluster(cluster.scheduler_address)
    try:
        tasks = [executor._task(SweepJob(SINGLE, COURSE, "bruce", seed)) for seed in range(3)]
    finally:
        executor.close()
    files = [args[2] for _, args in tasks]
    assert all(isinstance(f, Future) for f in files) and len({f.key for f in files}) == 1  # one per site
    sent = executor._sent(SweepJob(SINGLE, COURSE, "bruce", 0)).files
    assert sum(len(content) for _, content in sent.files) > 20_000  # what no longer goes with every run
    assert all(len(pickle.dumps(args[:2])) < 2_000 for _, args in tasks)  # what does: the job, a few names


def test_sent_files_are_written_once_per_machine_in_a_folder_named_by_their_content(tmp_path):
    one = FileSet.of({"behaviour/a.fsm": b"@States\n", "course/x/world.yaml": b"map: ../map.yaml\n"})
    folder = one.folder(tmp_path)
    assert (folder / "behaviour" / "a.fsm").read_bytes() == b"@States\n"
    written = (folder / "course" / "x" / "world.yaml").stat().st_mtime_ns
    assert one.folder(tmp_path) == folder and (folder / "course" / "x" / "world.yaml").stat().st_mtime_ns == written
    other = FileSet.of({"behaviour/a.fsm": b"@States\n+ s\n", "course/x/world.yaml": b"map: ../map.yaml\n"})
    assert other.folder(tmp_path) != folder and sorted(p.name for p in tmp_path.iterdir()) == sorted(
        [one.digest, other.digest])  # no half-written drafts left


def test_a_run_needs_only_the_files_sent_with_it(tmp_path):
    site = tmp_path / "lab" / "competition_field"
    shutil.copytree(ROOT / "maps" / "competition_field", site, ignore=shutil.ignore_patterns("default", "three*",
                                                                                              "distractors"))
    behaviour = tmp_path / "mine.fsm"
    shutil.copy(SINGLE, behaviour)
    params = tmp_path / "slow.yaml"
    params.write_text("approach:\n  max_speed: 0.8\n", encoding="utf-8")
    job = SweepJob(str(behaviour), str(site / "courses" / "fine_approach" / "world.yaml"), "bruce", 4,
                   parameters=str(params))
    made_here = run_job(job)
    sent = pack(job)
    shutil.rmtree(tmp_path / "lab")  # nothing of it is left on any disk: the run has what was sent
    behaviour.unlink()
    params.unlink()
    row = run_sent(job, sent)
    assert row["result"] == "finished" and row["behaviour"] == str(behaviour)
    assert same_run(row) == same_run(made_here)


def test_a_worker_killed_mid_sweep_costs_its_run_a_retry_not_the_sweep(cluster):
    from distributed import Client

    jobs = [SweepJob(SINGLE, COURSE, "bruce", seed) for seed in range(3)]
    killed = []
    with Client(cluster.scheduler_address, set_as_default=False) as watcher:
        def kill_a_busy_worker(row: dict) -> None:
            if killed:
                return
            busy = [worker for worker, keys in watcher.processing().items() if keys]
            assert busy, "no run was going on when the first finished"
            pid = watcher.run(os.getpid, workers=busy[:1])[busy[0]]
            os.kill(pid, signal.SIGKILL)
            killed.append(busy[0])

        executor = DaskCluster(cluster.scheduler_address)
        try:
            rows = sweep(jobs, executor, kill_a_busy_worker)
        finally:
            executor.close()
    assert killed
    assert [r["seed"] for r in rows] == [0, 1, 2]
    assert all(r["result"] == "finished" for r in rows), [r.get("error") for r in rows]
    # the runs started again are the runs they would have been
    assert [same_run(r) for r in rows] == [same_run(run_job(job)) for job in jobs]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.parametrize("extra, says", [
    (["--scheduler", f"tcp://127.0.0.1:{_free_port()}"], "no Dask scheduler answers there"),
    (["--scheduler", "tcp://127.0.0.1:8786", "--jobs", "2"], "give --jobs or --scheduler, not both"),
])
def test_a_cluster_that_cannot_be_used_is_one_line_and_status_2_before_any_run(extra, says, capsys):
    assert main(["sweep", SINGLE, "--course", "fine_approach", *extra]) == 2
    err = capsys.readouterr().err
    assert says in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err and "seed" not in err


def test_a_course_whose_map_cannot_travel_is_refused_before_any_run(cluster, tmp_path, capsys):
    course = tmp_path / "world.yaml"
    text = (ROOT / "maps" / "competition_field" / "courses" / "fine_approach" / "world.yaml").read_text()
    course.write_text(f"map: {ROOT / 'maps' / 'competition_field' / 'map.yaml'}\n" + text, encoding="utf-8")
    assert main(["sweep", SINGLE, "--course", str(course), "--scheduler", cluster.scheduler_address]) == 2
    err = capsys.readouterr().err
    assert "is an absolute path, which a worker cannot have" in err and len(err.strip().splitlines()) == 1
