"""What a course announces reaches a behaviour: every announced name passes ``check`` before the course is known."""

import pytest

from robomagellan.app import build_library
from robomagellan.organizational.world import COURSE_VARIABLE, is_known_variable
from robomagellan.sim.course import list_courses, load_course


@pytest.mark.parametrize("name", list_courses())
def test_every_announced_course_variable_is_accepted_by_check(name):
    library = build_library()
    announced = load_course(name).announced_variables()
    for variable in announced:
        assert is_known_variable(variable, library), variable


def test_the_final_cone_is_named_by_its_place_in_the_course_order():
    course = load_course("competition_field/three_cones")
    v = course.announced_variables()
    k = v["final.number"]
    assert course.cones[k - 1].final
    assert (v[f"cone{k}.latitude"], v[f"cone{k}.longitude"]) == (v["final.latitude"], v["final.longitude"])
    assert v["cone_count"] == len(course.cones) == 3


@pytest.mark.parametrize("typo", ["pose.latitud", "final", "map.bottom_left", "cone_counts", "map.top_left.latitude"])
def test_names_that_are_no_course_variable_are_still_refused(typo):
    assert not COURSE_VARIABLE.match(typo)
