"""The trajectory controller's action and world-model variables (table 3.1)."""

from __future__ import annotations

from ...declarations import action, condition, variable
from ...runtime.params import Param, ParamType
from .module import TrajectoryModule

MODULE = TrajectoryModule


@action("send_enable_path_follow", params=[
    Param("value", ParamType.INTEGER, doc="0 stop, 1 route, 2 route to the camera goal, 3 camera, 4 free velocity",
          minimum=0, maximum=4)],
    module=MODULE, doc="Set the trajectory controller's mode (the original's enable_follow_path).")
def send_enable_path_follow(ctx, value: int) -> None:
    ctx.module(MODULE).set_mode(value)


@variable("route_remaining", ParamType.NUMBER, "distance left along the route being followed (m)", module=MODULE)
def _route_remaining(ctx):
    return ctx.module(MODULE).remaining


@variable("route_goal_reached", ParamType.BOOLEAN, "the route being followed has been driven to its end",
          module=MODULE)
def _route_goal_reached(ctx):
    return bool(ctx.module(MODULE).goal_reached)


@condition("route_completed", module=MODULE,
           doc="True when the route being followed has been driven to its end (within the goal tolerance).")
def route_completed(ctx) -> bool:
    return bool(ctx.module(MODULE).goal_reached)
