"""The run report: result words, score, collisions, time per state, and the summary table."""

from robomagellan.mission.report import build_report, format_summary, time_per_state

TRUTH = {
    "course": "competition_field/three_cones", "robot": "bruce", "distance_driven": 250.0,
    "cones": [
        {"name": "bonus1", "final": False, "bonus": 0.5, "touched_at": 60.0, "was_moved": False, "knocked_over": False},
        {"name": "final", "final": True, "bonus": None, "touched_at": 200.0, "was_moved": False, "knocked_over": False},
    ],
    "collisions": [{"time": 12.5, "x": 3.0, "y": 4.0, "what": "obstacle:box", "part": "bumper", "speed": 0.3}],
}
TRANSITIONS = [{"t": 2.0, "from": "a", "to": "b", "line": 3}, {"t": 5.0, "from": "b", "to": "a", "line": 9},
               {"t": 6.5, "from": "a", "to": "c", "line": 4}]


def report(**overrides):
    args = dict(end_reason="settled", final_state="c", initial_state="a", sim_time_s=210.0, wall_time_s=4.2,
                transitions=TRANSITIONS, truth=TRUTH, routes=5, goals=2, behaviour="b.fsm", backend="sim", seed=3)
    args.update(overrides)
    return build_report(**args).as_dict()


def test_time_per_state_adds_every_visit():
    assert time_per_state(TRANSITIONS, "a", 10.0) == {"a": 3.5, "b": 3.0, "c": 3.5}


def test_finished_run_is_scored_and_collisions_listed():
    r = report()
    assert r["result"] == "finished" and r["end_reason"] == "settled"
    assert r["score"] == 100.0  # 200 s x 0.5
    assert r["cones_touched"] == ["bonus1", "final"]
    assert r["collisions"] == [{"t": 12.5, "x": 3.0, "y": 4.0, "what": "obstacle:box"}]
    assert r["replans"] == 3 and r["realtime_factor"] == 50.0 and r["distance_m"] == 250.0
    table = format_summary(r)
    assert "finished: touched the final cone" in table
    assert "100.0  = 200.0 s x 0.5 (bonus1)" in table
    assert "t=12.5 s at (3.0, 4.0): obstacle:box" in table


def test_without_the_final_cone_the_result_says_why_and_there_is_no_score():
    truth = dict(TRUTH, cones=[dict(TRUTH["cones"][1], touched_at=None)])
    assert report(truth=truth, end_reason="time_limit")["result"] == "timeout"
    assert report(truth=truth, end_reason="terminated")["result"] == "stopped"
    r = report(truth=truth, end_reason="error")
    assert r["result"] == "error" and r["score"] is None
    assert "score          none" in format_summary(r)
