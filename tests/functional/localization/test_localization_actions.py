"""The localization's behaviour-library entries drive the real module."""

import math

from robomagellan.executive.topics import ROUTE
from robomagellan.functional.localization import actions
from robomagellan.organizational.library import Library
from robomagellan.runtime.messages import Path, Pose2D

from ..helpers import FakeContext, drive_with_localization


def test_declared_with_the_original_names_and_parameters():
    library = Library()
    library.add_from(actions)
    assert [s.name for s in library.actions()] == ["request_set_origin"]
    assert [s.signature() for s in library.conditions()] == [
        "check_origin_received()", "distant_from_route(distance: number)", "odom_ok(max_sigma: number = 2.5)"]
    assert {v.name for v in library.variables()} == {"origin_received", "position_is_valid", "position_sigma"}


def test_the_strategy_states_b_c_and_e_through_the_library():
    seen = {}

    def during(rt, t):
        ctx = FakeContext(rt)
        if 0.5 <= t < 0.55:
            seen["ok_at_start"] = actions.odom_ok(ctx, max_sigma=2.5)
        if 3.0 <= t < 3.05:
            actions.request_set_origin(ctx)
            seen["received_while_averaging"] = actions.check_origin_received(ctx)
        if 6.0 <= t < 6.05:
            seen["received"] = actions.check_origin_received(ctx)
            seen["ok"] = actions.odom_ok(ctx, max_sigma=2.5)
            seen["strict"] = actions.odom_ok(ctx, max_sigma=0.05)
            seen["no_route"] = actions.distant_from_route(ctx, distance=5.0)
            seen["warnings"] = list(ctx.warnings)
            est = rt.module_named("localization").estimate()
            rt.bus.publish(ROUTE, Path(poses=(Pose2D(x=est.x - 10, y=est.y + 6), Pose2D(x=est.x + 10, y=est.y + 6))))
            seen["far"] = actions.distant_from_route(ctx, distance=5.0)
            seen["near"] = actions.distant_from_route(ctx, distance=7.0)
            seen["variables"] = (actions._origin_received(rt), actions._position_is_valid(rt),
                                 actions._position_sigma(rt))

    drive_with_localization(seed=11, seconds=6.1, command=lambda t: (0.0, 0.0), during=during)
    assert seen["ok_at_start"] is False  # no origin yet
    assert seen["received_while_averaging"] is False
    assert seen["received"] is True and seen["ok"] is True and seen["strict"] is False
    assert seen["no_route"] is False and seen["warnings"] == ["distant_from_route: no route yet (or an empty one): false"]
    assert seen["far"] is True and seen["near"] is False
    origin_received, valid, sigma = seen["variables"]
    assert origin_received is True and valid is True and 0.0 < sigma < 2.5 and not math.isnan(sigma)
