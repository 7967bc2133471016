"""The velocity arbiter: many modules may want to move the robot, one command goes out.

Modules publish velocity *requests* on ``/cmd_vel/<source>``; the arbiter
forwards the highest-priority *fresh* request on ``/cmd_vel`` at a fixed
rate, and zero when no request is fresh. A request is fresh for
``timeout`` seconds (0.25 s by default: five 20 Hz controller ticks), so a
source that stops asking - its state was left, its module failed - stops
moving the robot within a quarter of a second without anyone cleaning up.

Priorities, highest first:

1. ``stop``     - an explicit stop request (``requisitar_uma_paradinha``)
2. ``manual``   - the behaviour's own ``set_velocity``
3. ``approach`` - the camera approach controller
4. ``path``     - the trajectory (route-following) controller
5. ``dance``    - the thesis example's celebration

A behaviour's explicit command beats the automatic controllers, and a stop
beats everything. The automatic controllers check their own commands for
collisions; a ``manual`` (or ``dance``) request, which nobody else looked at,
goes out through the check a module gave for its source (:meth:`VelocityArbiter.guard`:
the route follower's collision monitor, with the map behind the robot).
The executive level's ``CommandGate`` still applies after this (dead-man,
manual RF mode, link loss, stale ``/cmd_vel``).
"""

from __future__ import annotations

import asyncio
import math
from collections.abc import Callable

from ..declarations import action
from ..executive import topics
from ..runtime.messages import Twist
from ..runtime.module import Module
from ..runtime.params import STALE_LIMIT, Param, ParamType

#: request sources, highest priority first
SOURCES: tuple[str, ...] = ("stop", "manual", "approach", "path", "dance")


class VelocityArbiter(Module):
    """Forwards the highest-priority fresh ``/cmd_vel/<source>`` request on ``/cmd_vel``."""

    name = "velocity"
    description = "arbitrates velocity requests into the one /cmd_vel"
    enabled_at_start = True
    PARAMETERS = (
        Param("rate", ParamType.NUMBER, 20.0, "output rate (Hz)", minimum=1.0, maximum=200.0),
        Param("timeout", ParamType.NUMBER, 0.25, "a request older than this is ignored (s)", minimum=0.01,
              maximum=STALE_LIMIT),
    )

    def __init__(self, runtime, **params) -> None:
        super().__init__(runtime, **params)
        self._out = self.bus.advertise(topics.CMD_VEL, Twist)
        self._requests = {s: self.bus.advertise(topics.cmd_vel_source(s), Twist) for s in SOURCES}
        self._latest: dict[str, tuple[Twist, float]] = {}
        self.active_source: str | None = None
        self._forward_pending = False
        #: per source, the check its requests go out through: (linear, angular) -> (linear, angular)
        self._guards: dict[str, Callable[[float, float], tuple[float, float]]] = {}
        for s in SOURCES:
            self.listen(topics.cmd_vel_source(s), Twist, self._receiver(s))

    def request(self, source: str, linear: float, angular: float) -> None:
        """Publish a request from ``source`` (what ``set_velocity`` does for ``manual``)."""
        self._requests[source].publish(Twist(linear=linear, angular=angular, stamp=self.clock.now()))

    def guard(self, source: str, check: Callable[[float, float], tuple[float, float]]) -> None:
        """Send ``source``'s requests out through ``check`` from now on (what it returns goes out)."""
        if source not in SOURCES:
            raise ValueError(f"no velocity source {source!r}; the sources are {', '.join(SOURCES)}")
        self._guards[source] = check

    def _receiver(self, source: str):
        def receive(twist: Twist) -> None:
            if not (math.isfinite(twist.linear) and math.isfinite(twist.angular)):
                return  # never forward a non-finite command
            self._latest[source] = (twist, self.clock.now())
            if self.enabled and not self._forward_pending:
                # Forward at once (no latency added to the winning request), once per
                # instant: requests published together yield one command, not a burst.
                self._forward_pending = True
                asyncio.get_running_loop().call_soon(self._forward)

        return receive

    def select(self) -> tuple[str | None, float, float]:
        """(winning source or None, linear, angular) for now."""
        now = self.clock.now()
        timeout = self.params["timeout"]
        for source in SOURCES:
            entry = self._latest.get(source)
            if entry is not None and now - entry[1] <= timeout:
                twist = entry[0]
                if source == "stop":
                    return source, 0.0, 0.0
                check = self._guards.get(source)
                if check is not None:
                    return (source, *check(twist.linear, twist.angular))
                return source, twist.linear, twist.angular
        return None, 0.0, 0.0

    def _forward(self) -> None:
        self._forward_pending = False
        source, linear, angular = self.select()
        self.active_source = source
        self._out.publish(Twist(linear=linear, angular=angular, stamp=self.clock.now()))

    async def run(self) -> None:
        async for _ in self.clock.rate(self.params["rate"]):
            if self.enabled:
                self._forward()


@action("set_velocity", params=[
    Param("linear", ParamType.NUMBER, 0.0, "forward speed (m/s)", aliases=("x",)),
    Param("angular", ParamType.NUMBER, 0.0, "yaw rate (rad/s, + = left)"),
    Param("y", ParamType.NUMBER, 0.0, "sideways speed (m/s); a differential robot cannot: must be 0")],
    module=VelocityArbiter,
    doc="Command a body velocity (a `manual` request: repeat it every tick, it lapses after 0.25 s).")
def set_velocity(ctx, linear: float, angular: float, y: float) -> None:
    if y != 0.0:
        ctx.warn(f"set_velocity: y = {y:g} ignored: this robot drives differentially and cannot move sideways")
    ctx.module(VelocityArbiter).request("manual", linear, angular)


@action("requisitar_uma_paradinha", params=[Param("value", ParamType.BOOLEAN, True, "true = stop now")],
        module=VelocityArbiter,
        doc="Stop request (the original's 'a little stop'): while it runs with true the robot is held still.")
def requisitar_uma_paradinha(ctx, value: bool) -> None:
    if value:
        ctx.module(VelocityArbiter).request("stop", 0.0, 0.0)
