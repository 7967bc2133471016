"""The simulator's training frames for the cone detector are pinned: planned from the seed, each rendered on its
own, on a fixed list of courses, and the shipped weights say which frames they learnt from.

Without this the shipped weights could not be remade: the frames came from every shipped course, through
one noise stream per course, so a course added or a frame's noise drawn differently changed every frame
after it, and nothing said so.
"""

from __future__ import annotations

import numpy as np

from robomagellan.functional.vision.weights import default_weights
from robomagellan.sim import labelled_frames
from robomagellan.sim.labelled_frames import (
    SAMPLE_EVERY,
    TRAINING_COURSES,
    VERSION,
    frame_digest,
    plan_frames,
    render_frames,
)


def test_a_planned_frame_rendered_alone_is_the_frame_rendered_in_its_set():
    plan = plan_frames(24, seed=5)
    together = list(render_frames(plan))
    for k in (0, 7, 13, 23):  # across courses: each frame depends on its plan alone
        alone = next(render_frames([plan[k]]))
        np.testing.assert_array_equal(alone.frame, together[k].frame)
        assert (alone.cones, alone.ignore) == (together[k].cones, together[k].ignore)


def test_the_plan_is_the_seeds_and_spans_the_training_courses_and_both_robots():
    plan = plan_frames(48, seed=5)
    assert plan == plan_frames(48, seed=5)
    assert plan != plan_frames(48, seed=6)
    assert {p.course for p in plan} == set(TRAINING_COURSES)
    assert {p.robot for p in plan} == set(labelled_frames.ROBOTS)
    assert [p.index for p in plan] == list(range(48))


def test_frames_aimed_at_cones_are_labelled_with_cones():
    frames = list(render_frames(plan_frames(24, seed=5)))
    labelled = sum(bool(f.cones) for f in frames)
    assert labelled >= 0.4 * len(frames)  # 70 % are aimed at a cone; some of those are cut off or hidden
    for f in frames:
        for x0, y0, x1, y1 in f.cones:
            assert 0 <= x0 < x1 <= f.frame.shape[1] and 0 <= y0 < y1 <= f.frame.shape[0]


def test_todays_simulator_draws_the_frames_the_shipped_weights_learnt_from():
    """If this fails, the simulator's camera or a training course changed what the training frames look like:
    the shipped weights cannot be remade. Bump ``labelled_frames.VERSION``, retrain
    (``python -m robomagellan train-detector /work/shared/vision-real``), re-validate (benchmarks/vision.py,
    benchmarks/vision_real.py) and ship the new file; ``train-detector --check`` says whether it is remade."""
    recorded = default_weights().about["simulated_frames"]
    assert recorded["version"] == VERSION
    assert recorded["courses"] == list(TRAINING_COURSES)
    assert recorded["sample_every"] == SAMPLE_EVERY
    plan = plan_frames(recorded["count"], recorded["seed"])[::SAMPLE_EVERY]
    assert [frame_digest(f) for f in render_frames(plan)] == recorded["sample"]
