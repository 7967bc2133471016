"""Whole runs: the thesis example on the stand-in robot, determinism, --watch, plugins."""

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

from robomagellan.app import RunConfig, SetupError, run

ROOT = Path(__file__).resolve().parents[1]
SQUARE_DANCE = ROOT / "behaviours" / "square_dance.fsm"


def test_square_dance_drives_5_m_turns_90_right_and_ends_in_desligar(tmp_path, capsys):
    report = tmp_path / "report.json"
    outcome = run(RunConfig(behaviour=str(SQUARE_DANCE), report=str(report)))
    assert outcome.final_state == "desligar"
    assert outcome.end_reason == "settled"
    truth = outcome.ground_truth  # the stand-in's own pose, not what the robot believes
    # Detection latency bounds the overshoot: /odom is up to one robot step old
    # (1/50 s), the controller sees it on its next tick (up to 1/20 s), and the
    # stop takes effect at the robot's next step (1/50 s): at most 0.09 s at
    # 1 m/s -> 0.09 m, at 1 rad/s -> 5.2 degrees. Never short: strict '>'.
    assert 5.0 < truth["pose"]["x"] <= 5.0 + 0.09 + 1e-9
    assert abs(truth["pose"]["y"]) < 1e-6
    turned = -truth["pose"]["theta_deg"]
    assert 90.0 < turned <= 90.0 + math.degrees(0.09) + 1e-6
    # the dance wiggles symmetrically: the path ends no further than it got
    assert truth["distance_m"] == pytest.approx(truth["pose"]["x"])
    data = json.loads(report.read_text())
    assert [(t["from"], t["to"]) for t in data["transitions"]] == [
        ("configuracoes_iniciais", "andar_5_metros_para_frente"),
        ("andar_5_metros_para_frente", "virar_para_direita"),
        ("virar_para_direita", "comemorar"),
        ("comemorar", "desligar"),
    ]
    assert data["final_state"] == "desligar" and data["end_reason"] == "settled" and data["result"] == "stopped"
    assert 5.0 < data["transitions"][1]["t"] < 5.2  # 5 m at 1 m/s
    assert data["sim_time_s"] > data["transitions"][-1]["t"]
    assert data["wall_time_s"] >= 0 and data["diagnostics"] == []


def test_a_simulated_run_keeps_opencv_on_its_own_thread_and_gives_the_pool_back():
    """A simulation works on the loop's thread alone (runtime/threads.py): OpenCV's pool would only spin."""
    import cv2

    before = cv2.getNumThreads()
    cv2.setNumThreads(3)
    try:
        seen = []
        run(RunConfig(behaviour=str(SQUARE_DANCE), time_limit=1.0),
            on_start=lambda rt, c: seen.append(cv2.getNumThreads()))
        assert seen == [1] and cv2.getNumThreads() == 3
    finally:
        cv2.setNumThreads(before)


def _run_subprocess(args, hashseed, cwd=ROOT):
    env = dict(os.environ, PYTHONHASHSEED=str(hashseed), PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, "-m", "robomagellan", *args], capture_output=True, text=True,
                          env=env, cwd=cwd, timeout=120)


def test_same_seed_same_run_in_different_processes(tmp_path):
    reports = []
    for hashseed in (1, 2):
        report = tmp_path / f"r{hashseed}.json"
        done = _run_subprocess(["run", str(SQUARE_DANCE), "--seed", "7", "--report", str(report)], hashseed)
        assert done.returncode == 0, done.stderr
        reports.append(json.loads(report.read_text()))
    a, b = reports
    assert a["transitions"] == b["transitions"]
    assert a["ground_truth"] == b["ground_truth"]  # bit for bit: floats compare exactly
    assert a["sim_time_s"] == b["sim_time_s"]


BEHAVIOUR_V1 = """@Actions
+ go : change_state
+ timer : add_timer
@Conditions
+ after : check_timer
@States
+ a
+ b
@FSM
+ a
    timer(name: t)
    after(name: t, time: 0.5) >> go(next: b)
+ b
    timer(name: t)
"""

BEHAVIOUR_V2 = BEHAVIOUR_V1.replace("@States\n+ a\n+ b\n", "@States\n+ a\n+ b\n+ c\n") + \
    "    after(name: t, time: 2) >> go(next: c)\n+ c\n"
BEHAVIOUR_BROKEN = BEHAVIOUR_V2.replace("go(next: c)", "go(next: nowhere)")
BEHAVIOUR_WITHOUT_C = BEHAVIOUR_V1.replace("+ a\n+ b\n", "+ a\n+ b\n+ d\n") + "+ d\n"


def _write(path: Path, text: str, version: int) -> None:
    path.write_text(text)
    stamp = 1_700_000_000_000_000_000 + version * 1_000_000_000  # distinct mtimes, whatever the filesystem
    os.utime(path, ns=(stamp, stamp))


def test_watch_swaps_a_valid_file_keeps_the_state_and_rejects_an_invalid_one(tmp_path, capsys):
    path = tmp_path / "live.fsm"
    _write(path, BEHAVIOUR_V1, 0)
    seen = {}

    def edit_during_the_run(runtime, controller):
        async def editor():
            await runtime.clock.sleep(1.0)   # in b since t = 0.55
            seen["before"] = controller.current
            _write(path, BEHAVIOUR_BROKEN, 1)
            await runtime.clock.sleep(1.0)   # rejected: still b, old machine running
            seen["after_broken"] = controller.current
            _write(path, BEHAVIOUR_V2, 2)   # valid: takes over in b; b -> c once t > 2 s
            await runtime.clock.sleep(3.0)
            seen["after_valid"] = controller.current
            _write(path, BEHAVIOUR_WITHOUT_C, 3)  # c is gone: back to the initial state a, whose
            await runtime.clock.sleep(0.5)       # timer (kept in the world model) sends it on to b
            seen["after_c_removed"] = controller.current
            runtime.stop("test done")

        runtime.spawn(editor(), "editor")

    outcome = run(RunConfig(behaviour=str(path), watch=True, time_limit=60), on_start=edit_during_the_run)
    err = capsys.readouterr().err
    assert seen == {"before": "b", "after_broken": "b", "after_valid": "c", "after_c_removed": "b"}
    assert "'nowhere' is not a declared state" in err and "not reloaded; still running the previous version" in err
    assert err.count("reloaded; now in state") == 2
    assert [(t["from"], t["to"]) for t in outcome.transitions] == [("a", "b"), ("b", "c"), ("c", "a"), ("a", "b")]
    # the world model was kept across the swap: timer t, created at t = 0, fired b -> c after 2 s
    b_to_c = outcome.transitions[1]
    assert 2.0 < b_to_c["t"] <= 2.3


def test_watch_on_a_file_replaced_by_a_fifo_rejects_it_at_once_and_keeps_running(tmp_path, capsys):
    """Reading a FIFO nobody writes would block the run for ever: the reload is refused on the spot."""
    path = tmp_path / "live.fsm"
    _write(path, BEHAVIOUR_V1, 0)
    seen = {}

    def swap_for_a_fifo(runtime, controller):
        async def editor():
            await runtime.clock.sleep(1.0)
            path.unlink()
            os.mkfifo(path)
            await runtime.clock.sleep(1.0)  # four polls of a FIFO
            seen["state"] = controller.current
            runtime.stop("test done")

        runtime.spawn(editor(), "editor")

    outcome = run(RunConfig(behaviour=str(path), watch=True, time_limit=60), on_start=swap_for_a_fifo)
    err = capsys.readouterr().err
    assert seen == {"state": "b"} and outcome.end_reason == "test done"
    assert f"{path}:1:1: error: behaviour file is not a regular file (a named pipe (FIFO))" in err
    assert err.count("not reloaded; still running the previous version") == 1  # once, until the file changes


PLUGIN = '''
from robomagellan.declarations import action, condition, variable
from robomagellan.runtime import Module, Param, ParamType


class Beacon(Module):
    """A user's module: counts to 3, then reports ready."""
    name = "beacon"
    enabled_at_start = True
    PARAMETERS = (Param("warm_up", ParamType.NUMBER, 0.3, "s before it is ready", minimum=0.0),)

    def __init__(self, runtime, **params):
        super().__init__(runtime, **params)
        self.ready = False

    async def run(self):
        await self.clock.sleep(self.params["warm_up"])
        self.ready = True


@condition("beacon_ready", doc="the beacon is ready")
def beacon_ready(ctx):
    return ctx.module(Beacon).ready


@action("shout", params=[Param("word", ParamType.TEXT)], doc="print a word")
def shout(ctx, word):
    ctx.print(word.upper())


@action("buggy", doc="always raises")
def buggy(ctx):
    raise KeyError("oops")
'''

PLUGIN_BEHAVIOUR = """@Actions
+ go : change_state
+ shout : shout
+ buggy : buggy
@Conditions
+ ready : beacon_ready
@States
+ waiting
+ done
@FSM
+ waiting
    buggy()
    ready() >> shout(word: listo) && go(next: done)
+ done
    go(next: terminate)
"""


def test_plugin_action_condition_and_module(tmp_path, capsys):
    plugin = tmp_path / "my_robot.py"
    plugin.write_text(PLUGIN)
    fsm = tmp_path / "p.fsm"
    fsm.write_text(PLUGIN_BEHAVIOUR)
    outcome = run(RunConfig(behaviour=str(fsm), plugins=[str(plugin)]))
    err = capsys.readouterr().err
    assert outcome.end_reason == "terminated"
    assert [(t["from"], t["to"]) for t in outcome.transitions] == [("waiting", "done"), ("done", "terminate")]
    assert outcome.transitions[0]["t"] == pytest.approx(0.3, abs=0.051)
    assert "LISTO" in err
    buggy = [d for d in outcome.diagnostics if "buggy" in d["message"]]
    assert len(buggy) == 1  # reported once although it failed on every tick
    defined = PLUGIN.splitlines().index('@action("buggy", doc="always raises")') + 1
    assert buggy[0]["message"] == f"{fsm}:12:5: error: action buggy from {plugin}:{defined} failed: KeyError: 'oops'"


def test_a_plugins_module_takes_its_parameters_from_the_file_too(tmp_path):
    plugin = tmp_path / "my_robot.py"
    plugin.write_text(PLUGIN)
    fsm = tmp_path / "p.fsm"
    fsm.write_text(PLUGIN_BEHAVIOUR)
    params = tmp_path / "p.yaml"
    params.write_text("beacon:\n  warm_up: 1.5\n")
    outcome = run(RunConfig(behaviour=str(fsm), plugins=[str(plugin)], parameters=str(params)))
    assert outcome.transitions[0]["t"] == pytest.approx(1.5, abs=0.051)
    params.write_text("beacon:\n  warm_up: -1\n")
    with pytest.raises(SetupError, match=r"p.yaml:2: field 'beacon.warm_up': parameter 'warm_up' must be >= 0"):
        run(RunConfig(behaviour=str(fsm), plugins=[str(plugin)], parameters=str(params)))


def test_a_plugin_that_fails_to_import_is_one_line_with_its_line(tmp_path):
    plugin = tmp_path / "bad.py"
    plugin.write_text("import math\n\nVALUE = math.sqrt(-1)\n")
    with pytest.raises(SetupError) as info:
        run(RunConfig(behaviour=str(SQUARE_DANCE), plugins=[str(plugin)]))
    assert str(info.value) == f"{plugin}:3: cannot load plugin: ValueError: math domain error"


def test_a_behaviour_with_errors_does_not_start(tmp_path):
    fsm = tmp_path / "bad.fsm"
    fsm.write_text(PLUGIN_BEHAVIOUR)  # without the plugin, its names are unknown
    with pytest.raises(SetupError) as info:
        run(RunConfig(behaviour=str(fsm)))
    assert "unknown action 'shout'" in str(info.value)


def _top_speed(backend) -> float:
    """The true robot's fastest speed over the run, from the simulator's 10 Hz ground truth."""
    samples = backend.truth.trajectory
    return max(math.hypot(x1 - x0, y1 - y0) / (t1 - t0)
               for (t0, x0, y0, _), (t1, x1, y1, _) in zip(samples, samples[1:]) if t1 > t0)


def test_a_parameter_file_tunes_the_modules_and_the_report_says_so(tmp_path):
    from robomagellan.mission.report import format_summary
    from robomagellan.sim import SimBackend

    behaviour = str(ROOT / "behaviours" / "robomagellan.fsm")
    params = tmp_path / "slow.yaml"
    params.write_text("trajectory:\n  max_speed: 0.5\napproach:\n  max_speed: 0.4\n")
    seen = {}

    def look(rt, controller):
        seen.update(trajectory=rt.module_named("trajectory").params["max_speed"],
                    approach=rt.module_named("approach").params["max_speed"],
                    camera_height=rt.module_named("vision").params["camera_height"])

    default_backend = SimBackend("fine_approach", "bruce")
    default = run(RunConfig(behaviour=behaviour, time_limit=60), backend=default_backend).as_dict()
    backend = SimBackend("fine_approach", "bruce")
    tuned = run(RunConfig(behaviour=behaviour, time_limit=60, parameters=str(params)), backend=backend,
                on_start=look).as_dict()
    # the file's values over the robot profile's (the approach's top speed) and beside them (the camera's mount)
    assert seen == {"trajectory": 0.5, "approach": 0.4, "camera_height": backend.robot.camera.height}
    assert tuned["parameters"] == {"trajectory": {"max_speed": 0.5}, "approach": {"max_speed": 0.4}}
    assert "parameters     trajectory.max_speed=0.5, approach.max_speed=0.4" in format_summary(tuned)
    assert default["parameters"] == {} and "parameters" not in format_summary(default)
    assert tuned["result"] == default["result"] == "finished"
    assert _top_speed(backend) <= 0.5 * 1.05 < _top_speed(default_backend)
    assert tuned["score"] > default["score"]


def test_a_parameter_file_with_a_mistake_stops_the_run_before_it_starts(tmp_path):
    params = tmp_path / "typo.yaml"
    params.write_text("trajectory:\n  max_sped: 0.5\n")
    with pytest.raises(SetupError) as err:
        run(RunConfig(behaviour=str(SQUARE_DANCE), parameters=str(params)))
    assert str(err.value).startswith(f"{params}:2: field 'trajectory.max_sped': unknown parameter 'max_sped'; "
                                     "did you mean 'max_speed'?")


@pytest.mark.parametrize("module, parameter", [("velocity", "timeout"), ("trajectory", "pose_timeout"),
                                               ("vision", "max_frame_age")])
def test_a_parameter_file_cannot_switch_off_a_stop_on_stale_inputs(tmp_path, module, parameter):
    from robomagellan.runtime.params import STALE_LIMIT

    params = tmp_path / "lax.yaml"
    params.write_text(f"{module}:\n  {parameter}: 60\n")
    with pytest.raises(SetupError, match=rf"must be <= {STALE_LIMIT}, got 60"):
        run(RunConfig(behaviour=str(SQUARE_DANCE), parameters=str(params)))
    params.write_text(f"{module}:\n  {parameter}: {STALE_LIMIT}\n")  # as lax as it may be: accepted
    outcome = run(RunConfig(behaviour=str(SQUARE_DANCE), parameters=str(params), time_limit=5))
    assert outcome.parameters == {module: {parameter: STALE_LIMIT}}


def test_a_module_the_backend_brings_itself_still_takes_the_files_parameters(tmp_path):
    from robomagellan.executive.kinematic import KinematicBackend
    from robomagellan.functional.velocity import VelocityArbiter

    class WithOwnArbiter(KinematicBackend):
        def install(self, runtime):
            super().install(runtime)
            runtime.add_module(VelocityArbiter, timeout=0.1)  # the backend's own, with its own setting

    params = tmp_path / "p.yaml"
    params.write_text("velocity:\n  timeout: 0.3\n")
    seen = []
    run(RunConfig(behaviour=str(SQUARE_DANCE), parameters=str(params), time_limit=5), backend=WithOwnArbiter(),
        on_start=lambda rt, c: seen.append(rt.module_named("velocity").params["timeout"]))
    assert seen == [0.3]
