"""The trajectory controller's behaviour-library entries drive the real module."""

from robomagellan.functional.trajectory import actions
from robomagellan.organizational.library import Library

from ..helpers import FakeContext, follow_route


def test_declared_with_the_original_name_and_parameter():
    library = Library()
    library.add_from(actions)
    assert [s.signature() for s in library.actions()] == ["send_enable_path_follow(value: integer)"]
    spec = library.get("send_enable_path_follow")
    assert spec.params.lookup("value").maximum == 4
    assert [s.signature() for s in library.conditions()] == ["route_completed()"]
    assert {v.name for v in library.variables()} == {"route_remaining", "route_goal_reached"}


def test_send_enable_path_follow_stops_and_resumes_the_robot():
    seen = {}

    def during(rt, t):
        ctx = FakeContext(rt)
        if 3.0 <= t < 3.05:
            seen["completed_early"] = actions.route_completed(ctx)
            actions.send_enable_path_follow(ctx, value=0)
            seen["remaining"] = actions._route_remaining(ctx)
        if 4.5 <= t < 4.55:
            seen["stopped_speed"] = rt.module_named("synthetic_robot").truth.linear
            actions.send_enable_path_follow(ctx, value=1)

    result = follow_route(12, [(0, 0), (8, 0)], seconds=30.0, during=during)
    assert 4.0 < seen["remaining"] < 7.0 and seen["completed_early"] is False
    assert abs(seen["stopped_speed"]) < 0.02
    assert result.trajectory.goal_reached and actions._route_goal_reached(FakeContext(result.robot.runtime)) is True
    assert actions.route_completed(FakeContext(result.robot.runtime)) is True
