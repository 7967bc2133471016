"""The thesis example's celebration: a short wiggle that ends facing where it began.

``dance()`` starts it (calling it again while it runs changes nothing, since
state lines repeat every tick); ``dance_complete()`` is true once it is over.
The wiggle turns left, right twice as long, then left again at the same
rate, so the net heading change is zero; it only progresses while the
velocity arbiter forwards it (a behaviour's own ``set_velocity`` still
fresh from the previous state masks it for a moment).
"""

from __future__ import annotations

from ..declarations import action, condition
from ..executive import topics
from ..runtime.messages import Twist
from ..runtime.module import Module
from ..runtime.params import Param, ParamType
from .velocity import VelocityArbiter


class Dance(Module):
    """Publishes the wiggle on ``/cmd_vel/dance`` (the lowest velocity priority)."""

    name = "dance"
    description = "the thesis example's celebration wiggle"
    enabled_at_start = True
    PARAMETERS = (
        Param("turn_rate", ParamType.NUMBER, 1.5, "yaw rate of the wiggle (rad/s)", minimum=0.1, maximum=10.0),
        Param("swing", ParamType.NUMBER, 0.6, "duration of the first and last swing (s)", minimum=0.05, maximum=60.0),
        Param("rate", ParamType.NUMBER, 20.0, "command rate (Hz)", minimum=1.0, maximum=200.0),
    )

    def __init__(self, runtime, **params) -> None:
        super().__init__(runtime, **params)
        self._cmd = self.bus.advertise(topics.cmd_vel_source("dance"), Twist)
        self.started = False
        self.complete = False
        self._step = 0

    def start(self) -> None:
        """Begin the wiggle unless it has already been danced."""
        self.started = True

    def _yaw_rate(self, step: int) -> float | None:
        # Counted in command periods, not seconds, so the swings are exactly
        # symmetric whatever the rounding of the clock.
        w = self.params["turn_rate"]
        swing = max(1, round(self.params["swing"] * self.params["rate"]))
        if step < swing:
            return w
        if step < 3 * swing:
            return -w
        if step < 4 * swing:
            return w
        return None

    async def run(self) -> None:
        async for now in self.clock.rate(self.params["rate"]):
            if not self.started or self.complete or not self.enabled:
                continue
            yaw = self._yaw_rate(self._step)
            if yaw is None:
                self.complete = True
                self._cmd.publish(Twist(stamp=now))
                self.report(complete=True)
                continue
            self._cmd.publish(Twist(angular=yaw, stamp=now))
            if self._driving():
                self._step += 1  # the wiggle only progresses while it really moves the robot

    def _driving(self) -> bool:
        """Whether the velocity arbiter forwards the dance (a fresher request may mask it)."""
        if not self.runtime.has_module(VelocityArbiter):
            return True
        return self.runtime.module(VelocityArbiter).active_source == "dance"


@action("dance", module=Dance, doc="Start the celebration wiggle (once; it ends by itself).")
def dance(ctx) -> None:
    ctx.module(Dance).start()


@condition("dance_complete", module=Dance, doc="True once the wiggle started by dance() is over.")
def dance_complete(ctx) -> bool:
    return ctx.module(Dance).complete
