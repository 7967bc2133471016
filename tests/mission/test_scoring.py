"""RoboGames scoring: seconds times bonus multipliers; no final cone, no score."""

import math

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
             ConeOutcome("late", False, 0.5, 100.5),  # touched after the final cone, on the way out
             ConeOutcome("with_it", False, 0.8, 100.0),  # at the final cone's very instant: still before it ends
             final(100.0)]
    score = robogames_score(cones)
    assert score.value == pytest.approx(100.0 * 0.9 * 0.8)
    assert dict(score.void) == {"moved": "moved", "fallen": "knocked over", "late": "touched after the final cone"}
    assert score.counted == ("ok", "with_it")


def test_a_bonus_cone_without_a_multiplier_between_0_and_1_does_not_count():
    """A multiplier of 1 or more would not be a bonus, 0 would zero the score: both are a course's mistake."""
    bad = [("none", None), ("zero", 0.0), ("one", 1.0), ("big", 1.5), ("nan", math.nan), ("inf", math.inf)]
    score = robogames_score([ConeOutcome(name, False, m, 10.0) for name, m in bad] + [final(50.0)])
    assert score.value == 50.0 and score.counted == ()
    assert dict(score.void) == {name: f"no valid multiplier ({m!r})" for name, m in bad}


def test_a_run_without_a_final_cone_at_all_has_no_score():
    score = robogames_score([ConeOutcome("b1", False, 0.5, 40.0)])
    assert (score.value, score.elapsed_s, score.counted) == (None, None, ())


# When the run's clock starts (the simulator's ground truth) ---------------------------------------------

_DRIVE_AT_ONCE = """A behaviour that ignores the start button: it drives off as soon as it runs.
@Actions
+ definir_velocidade: set_velocity
@States
+ andar
@FSM
+ andar
\tdefinir_velocidade(linear: 0.4, angular: 0)
"""


def _run_on_fine_approach(behaviour: str, tmp_path):
    import io

    from robomagellan.app import RunConfig, run
    from robomagellan.sim import SimBackend

    path = tmp_path / "b.fsm"
    path.write_text(behaviour)
    backend = SimBackend("fine_approach", "bruce")
    run(RunConfig(behaviour=str(path), time_limit=5.0), backend=backend, out=io.StringIO())
    return backend


def test_the_clock_starts_at_the_green_press_but_never_after_the_robot_left(tmp_path):
    backend = _run_on_fine_approach(_DRIVE_AT_ONCE, tmp_path)
    (green,) = [b.at for b in backend.course.buttons if b.button == "green"]
    assert backend.truth.green_presses == [pytest.approx(green)]
    # it drove off long before the green press: the clock started when it moved (the first 5 cm)
    moved = next(t for t, x, y, _ in backend.truth.trajectory
                 if math.hypot(x - backend.truth.trajectory[0][1], y - backend.truth.trajectory[0][2]) > 0.05)
    assert backend.truth.start_time() == moved < 1.0 < green
    # one that waits for the button (the default behaviour does) starts on the press
    waits = _DRIVE_AT_ONCE.replace("+ definir_velocidade: set_velocity", "+ definir_velocidade: set_velocity\n"
                                   "+ mudar_estado: change_state\n@Conditions\n+ botao_verde: check_green_button")
    waits = waits.replace("+ andar\n@FSM", "+ esperar\n+ andar\n@FSM\n+ esperar\n\tbotao_verde() >> "
                          "mudar_estado(next: andar)")
    assert _run_on_fine_approach(waits, tmp_path).truth.start_time() == pytest.approx(green)
