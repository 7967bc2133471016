"""The localization's actions, conditions and world-model variables (tables 3.1 and 3.2).

Names and parameters are the original robot's. Conditions are level-based:
reading one never clears it.
"""

from __future__ import annotations

import math

from ...declarations import action, condition, variable
from ...runtime.params import Param, ParamType
from .module import DEFAULT_MAX_SIGMA, LocalizationModule

MODULE = LocalizationModule


@action("request_set_origin", module=MODULE,
        doc="Make the current GPS position (averaged over a few fixes) the origin of the local frame.")
def request_set_origin(ctx) -> None:
    ctx.module(MODULE).request_set_origin()


@condition("check_origin_received", module=MODULE,
           doc="True once the origin is set (and no requested one is still being averaged).")
def check_origin_received(ctx) -> bool:
    return bool(ctx.module(MODULE).origin_received)


@condition("odom_ok", params=[
    Param("max_sigma", ParamType.NUMBER, DEFAULT_MAX_SIGMA, "largest acceptable 1-sigma position error (m)",
          minimum=0.0)],
    module=MODULE, doc="True when the origin is set and the pose estimate is accurate enough to plan from.")
def odom_ok(ctx, max_sigma: float) -> bool:
    return bool(ctx.module(MODULE).odom_ok(max_sigma))


@condition("distant_from_route", params=[Param("distance", ParamType.NUMBER, doc="metres", minimum=0.0)],
           module=MODULE, doc="True when the robot is farther than `distance` from the planned route (replan).")
def distant_from_route(ctx, distance: float) -> bool:
    off = ctx.module(MODULE).distance_from_route()
    if math.isnan(off):
        ctx.warn("distant_from_route: no route yet (or an empty one): false")
        return False
    return off > distance


@variable("origin_received", ParamType.BOOLEAN, "the local frame's origin is set", module=MODULE)
def _origin_received(ctx):
    return bool(ctx.module(MODULE).origin_received)


@variable("position_is_valid", ParamType.BOOLEAN, f"what odom_ok() tests with its default ({DEFAULT_MAX_SIGMA} m)",
          module=MODULE)
def _position_is_valid(ctx):
    return bool(ctx.module(MODULE).odom_ok(DEFAULT_MAX_SIGMA))


@variable("position_sigma", ParamType.NUMBER, "1-sigma position uncertainty of the estimate (m)", module=MODULE)
def _position_sigma(ctx):
    return float(ctx.module(MODULE).position_sigma)
