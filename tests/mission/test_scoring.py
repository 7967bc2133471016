"""RoboGames scoring: seconds times bonus multipliers; no final cone, no score."""

import pytest

from robomagellan.mission.scoring import ConeOutcome, robogames_score


def final(t):
    return ConeOutcome("final", True, None, t)


def test_time_times_each_counted_bonus_multiplier():
    cones = [ConeOutcome("b1", False, 0.5, 40.0), ConeOutcome("b2", False, 0.8, 90.0), final(200.0)]
    score = robogames_score(cones, start_time=10.0)
    assert score.elapsed_s == 190.0
    assert score.value == pytest.approx(190.0 * 0.5 * 0.8)
    assert score.counted == ("b1", "b2") and score.void == ()


def test_no_final_cone_no_score_even_with_bonuses():
    score = robogames_score([ConeOutcome("b1", False, 0.5, 40.0), final(None)])
    assert score.value is None and score.elapsed_s is None


def test_moved_knocked_over_and_late_bonus_cones_do_not_count():
    cones = [ConeOutcome("moved", False, 0.5, 10.0, moved=True),
             ConeOutcome("fallen", False, 0.5, 20.0, knocked_over=True),
             ConeOutcome("untouched", False, 0.5, None),
             ConeOutcome("ok", False, 0.9, 30.0),
             final(100.0)]
    score = robogames_score(cones)
    assert score.value == pytest.approx(90.0)
    assert dict(score.void) == {"moved": "moved", "fallen": "knocked over"}
    assert score.counted == ("ok",)
