"""Run-time failures are still results: a module that fails mid-run, a report that cannot be written.

The run's summary always comes first; the exit status says the run is not to
be trusted (1), and nothing of the run is lost. A JSON report is strict JSON.
"""

from __future__ import annotations

import json
import math
import os
import resource
import signal
import subprocess
import sys
from pathlib import Path

from robomagellan.cli import main
from robomagellan.fileio import to_json
from robomagellan.mission.sweep import SweepJob, describe, run_job

from .hostile.corpus import BEHAVIOUR

ROOT = Path(__file__).resolve().parents[1]

BREAKER = '''
from robomagellan.runtime import Module


class Breaker(Module):
    """A user's module with a bug: it raises 0.5 s into the run."""
    name = "breaker"
    enabled_at_start = True

    async def run(self):
        await self.clock.sleep(0.5)
        raise ZeroDivisionError("the breaker's own bug")
'''

WAIT = BEHAVIOUR.replace("time: 1", "time: 2")  # a behaviour that waits 2 s, then ends


def _files(tmp_path: Path) -> tuple[Path, Path]:
    (tmp_path / "breaker.py").write_text(BREAKER, encoding="utf-8")
    (tmp_path / "wait.fsm").write_text(WAIT, encoding="utf-8")
    return tmp_path / "wait.fsm", tmp_path / "breaker.py"


def test_a_module_that_fails_mid_run_is_exit_status_1_with_the_summary_and_the_report(tmp_path, capsys):
    fsm, plugin = _files(tmp_path)
    report = tmp_path / "report.json"
    status = main(["run", str(fsm), "--plugin", str(plugin), "--backend", "kinematic", "--quiet",
                   "--report", str(report)])
    out = capsys.readouterr().out
    assert status == 1
    assert "failed         module breaker failed: ZeroDivisionError: the breaker's own bug" in out
    written = json.loads(report.read_text(encoding="utf-8"))
    assert written["failed_modules"] == ["breaker"] and written["end_reason"] == "terminated"


def test_the_same_run_without_the_failing_module_is_exit_status_0(tmp_path, capsys):
    fsm, _ = _files(tmp_path)
    assert main(["run", str(fsm), "--backend", "kinematic", "--quiet"]) == 0
    assert "failed " not in capsys.readouterr().out


def test_a_report_that_cannot_be_written_loses_nothing_else(tmp_path):
    """A full disk at the end: the summary is printed, the message says where, the old report is intact."""
    fsm, _ = _files(tmp_path)
    report = tmp_path / "report.json"
    report.write_text('{"old": true}\n', encoding="utf-8")

    def small_files() -> None:  # the file size limit a full disk amounts to, for this process alone
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, (64, 64))

    done = subprocess.run([sys.executable, "-m", "robomagellan", "run", str(fsm), "--backend", "kinematic",
                           "--quiet", "--report", str(report)], check=False, capture_output=True, text=True, cwd=tmp_path,
                          preexec_fn=small_files, timeout=120, env=dict(os.environ, PYTHONPATH=str(ROOT)))
    assert done.returncode == 1, done.stderr
    assert "result" in done.stdout and "final state" in done.stdout  # the summary first
    (line,) = done.stderr.splitlines()
    assert line.startswith(f"--report {report}: the report could not be written (File too large)")
    assert report.read_text(encoding="utf-8") == '{"old": true}\n'  # written whole or not at all
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".report.json")] == []  # no leftover


def test_a_sweep_row_of_a_run_with_a_failed_module_says_so_and_the_sweep_goes_on(tmp_path):
    fsm, plugin = _files(tmp_path)
    row = run_job(SweepJob(str(fsm), "brasilia_block/odometry_route", "bruce", 0, time_limit=3.0,
                           plugins=(str(plugin),)))
    assert row["error"] == "module breaker failed: ZeroDivisionError: the breaker's own bug"
    assert row["result"] != "error" and "score" in row  # the run's figures are kept
    assert describe(row).endswith("; error: module breaker failed: ZeroDivisionError: the breaker's own bug")
    lost = {"result": "error", "error": "lost 3 times (a worker died)"}
    assert describe(lost) == "error: lost 3 times (a worker died)"


def test_a_json_report_never_holds_nan_or_infinity():
    data = {"distance_m": math.nan, "poses": [1.0, math.inf, -math.inf, (2.5, math.nan)], "n": 3, "s": "nan"}
    text = to_json(data)
    assert "NaN" not in text and "Infinity" not in text
    assert json.loads(text) == {"distance_m": None, "poses": [1.0, None, None, [2.5, None]], "n": 3, "s": "nan"}
