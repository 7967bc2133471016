"""Whole RoboMagellan runs on the simulator, asserted on its ground truth (SPEC 5, 8; issue 6).

- ``python -m robomagellan run behaviours/robomagellan.fsm`` with every
  default (default course, bruce, seed 0, headless): the final cone touched,
  nothing else touched; run twice, in two processes with different hash
  seeds, at the same time: the same report to the last digit;
- ``robomagellan_multi.fsm`` on ``three_cones``: both bonus cones, in the
  course's order, then the final one, and the score counts them;
- thesis test 2 (``thesis_odometry_route.fsm`` on ``brasilia_block/odometry_route``):
  a push carries the robot off its route, ``distant_from_route`` replans, it
  reaches the goal.
"""

from __future__ import annotations

import io
import json
import math
import os
import subprocess
import sys
from pathlib import Path

from robomagellan.app import RunConfig, run
from robomagellan.executive import topics
from robomagellan.functional.polyline import Polyline
from robomagellan.geo.geodesy import LocalFrame
from robomagellan.mission.report import comparable
from robomagellan.runtime.messages import NavSatFix, Path as PathMsg, Transition, Twist
from robomagellan.sim import SimBackend
from robomagellan.sim.course import load_course

ROOT = Path(__file__).resolve().parents[2]
BEHAVIOURS = ROOT / "behaviours"


def _cli_run(report: Path, hashseed: int) -> subprocess.Popen:
    env = dict(os.environ, PYTHONHASHSEED=str(hashseed), PYTHONPATH=str(ROOT))
    return subprocess.Popen([sys.executable, "-m", "robomagellan", "run", "behaviours/robomagellan.fsm",
                             "--report", str(report)], cwd=ROOT, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def test_the_default_run_touches_the_final_cone_without_collision_and_repeats_to_the_last_digit(tmp_path):
    reports = [tmp_path / "a.json", tmp_path / "b.json"]
    runs = [_cli_run(r, hashseed) for r, hashseed in zip(reports, (1, 2))]  # both cores: side by side
    for done in runs:
        out, err = done.communicate(timeout=600)
        assert done.returncode == 0, err
        assert "Traceback" not in err
    a, b = (json.loads(r.read_text()) for r in reports)
    assert "result         finished: touched the final cone" in out
    # ground truth: the final cone touched by the bumper, nothing else touched at all
    truth = a["ground_truth"]
    assert a["result"] == "finished" and a["final_state"] == "fim" and a["cones_touched"] == ["final"]
    (cone,) = truth["cones"]
    assert cone["touched_by"] == "bumper" and not cone["knocked_over"]
    assert a["collisions"] == [] and truth["contacts"] == 1  # the one contact is the final cone
    assert a["course"] == "competition_field/default" and a["robot"] == "bruce" and a["seed"] == 0
    # no bonus cone on this course: the seconds from the start signal (the course's green press) to the touch
    (start,) = [b.at for b in load_course("default").buttons if b.button == "green"]
    assert a["score_detail"]["started_at_s"] == start > 0.0
    assert a["score"] == round(cone["touched_at"] - start, 3) < 400.0
    assert a["replans"] >= 1  # the unmapped obstacles on the way were planned around
    assert comparable(a) == comparable(b)


def test_multi_touches_the_bonus_cones_in_course_order_then_the_final_one():
    backend = SimBackend("competition_field/three_cones", "bruce")
    outcome = run(RunConfig(behaviour=str(BEHAVIOURS / "robomagellan_multi.fsm"), time_limit=1200.0),
                  backend=backend, out=io.StringIO())
    r = outcome.as_dict()
    cones = {c["name"]: c for c in r["ground_truth"]["cones"]}
    assert r["result"] == "finished" and r["final_state"] == "fim"
    assert r["cones_touched"] == ["bonus_1", "bonus_2", "final"]  # in order of touch (ground truth)
    assert cones["bonus_1"]["touched_at"] < cones["bonus_2"]["touched_at"] < cones["final"]["touched_at"]
    assert all(c["touched_by"] == "bumper" and not c["knocked_over"] for c in cones.values())
    assert r["collisions"] == []
    # the bonus cones were touched gently enough to count (not moved, not knocked over)
    assert r["score_detail"]["bonus_counted"] == ["bonus_1", "bonus_2"]
    (start,) = [b.at for b in backend.course.buttons if b.button == "green"]
    assert math.isclose(r["score"], round((cones["final"]["touched_at"] - start) * 0.5 * 0.7, 3), abs_tol=1e-3)


def test_thesis_test_2_a_push_off_the_route_replans_and_the_robot_reaches_the_goal():
    backend = SimBackend("brasilia_block/odometry_route", "bruce", camera=False)  # no cone to see here
    seen: dict[str, object] = {"routes": []}

    def on_start(rt, _controller):
        rt.bus.listen(topics.ROUTE, PathMsg, seen["routes"].append)
        rt.bus.listen(topics.ORIGIN, NavSatFix, lambda o: seen.setdefault("origin", o))
        trajectory = rt.module_named("trajectory")
        rt.bus.listen(topics.FSM_TRANSITION, Transition,
                      lambda t: seen.setdefault("modes", []).append((t.target, trajectory.mode)))
        rt.bus.listen(topics.cmd_vel_source("path"), Twist,
                      lambda c: seen.setdefault("path_commands", []).append(c.stamp))

        async def push_off_the_route():
            await rt.clock.sleep_until(60.0)  # cruising on the first route
            _, _, heading = backend.world.pose()
            backend.push(1.5 * math.sin(heading), -1.5 * math.cos(heading), 4.0)  # to its right, 6 m

        rt.spawn(push_off_the_route(), "push")

    outcome = run(RunConfig(behaviour=str(BEHAVIOURS / "thesis_odometry_route.fsm"), time_limit=600.0),
                  backend=backend, out=io.StringIO(), on_start=on_start)
    r = outcome.as_dict()
    states = [(t["from"], t["to"]) for t in r["transitions"]]
    assert states == [("configuracao", "calcular_rota_ao_alvo"), ("calcular_rota_ao_alvo", "aproximar_cruzeiro"),
                      ("aproximar_cruzeiro", "recalcular_rota"), ("recalcular_rota", "aproximar_cruzeiro"),
                      ("aproximar_cruzeiro", "fim")]
    replanned_at = r["transitions"][2]["t"]
    assert 60.0 < replanned_at < 64.0  # 3 m off at 1.5 m/s, while the follower steers back
    # On ground truth: the robot really was carried more than 3 m off the first route ...
    origin = seen["origin"]
    local = LocalFrame(origin.latitude, origin.longitude, origin.altitude)
    first_route = Polyline(seen["routes"][0].points)
    site = backend.course.site

    def off_route(x: float, y: float) -> float:
        return first_route.distance_to(*local.to_xy(*site.to_lat_lon(x, y)))

    assert max(off_route(x, y) for t, x, y, _ in backend.truth.trajectory if t <= replanned_at) > 3.0
    # ... replanned once from where it was, without stopping, and drove on to the goal
    assert r["routes"] == 2 and len(seen["routes"]) == 2
    back_on_route = r["transitions"][3]["t"]
    # the follower kept following (the old route) while the new one was computed
    assert seen["modes"][2:4] == [("recalcular_rota", 1), ("aproximar_cruzeiro", 1)]
    commands = [t for t in seen["path_commands"] if replanned_at <= t <= back_on_route]
    assert len(commands) >= 0.9 * 20 * (back_on_route - replanned_at)  # at its 20 Hz
    assert r["ground_truth"]["distance_to_final_cone"] < 3.0  # the goal; the GPS's error is all that is left
    assert r["collisions"] == [] and r["final_state"] == "fim"
