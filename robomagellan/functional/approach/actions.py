"""The approach controller's action and condition (table 3.1)."""

from __future__ import annotations

from ...declarations import action, condition
from ...runtime.params import Param, ParamType
from ..trajectory.module import TrajectoryModule
from .controller import ApproachMode
from .module import ApproachModule

MODULE = ApproachModule


@action("send_enable_follow_camera", params=[Param("value", ParamType.BOOLEAN)], module=MODULE,
        doc="Start (true) or stop (false) the camera approach; the route follower goes to mode 3 or 0.")
def send_enable_follow_camera(ctx, value: bool) -> None:
    approach = ctx.module(MODULE)
    # Like the original (follow_camera and enable_follow_path 3/0 together); a run
    # without a route follower (a fine-approach test) has nothing to switch.
    trajectory = ctx.module(TrajectoryModule) if ctx.runtime.has_module(TrajectoryModule) else None
    if value:
        if trajectory is not None:
            trajectory.set_mode(3)
        approach.enable()
    else:
        approach.disable()
        if trajectory is not None:
            trajectory.set_mode(0)


@condition("approach_stopped", module=MODULE,
           doc="True when the enabled approach has given up: cone lost and not found again, or crept without a touch.")
def approach_stopped(ctx) -> bool:
    approach = ctx.module(MODULE)
    return bool(approach.enabled and approach.controller.mode is ApproachMode.STOPPED)

