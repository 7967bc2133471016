"""Conditions a behaviour file can ask about the link to the boards."""

from __future__ import annotations

from typing import Any

from ..declarations import condition
from ..executive import topics

#: /link older than this counts as down (the conversion layer publishes it
#: at 10 Hz; in simulation it is always up).
LINK_MAX_AGE = 0.5


@condition("link_ok", module="boards",
           doc="True while the robot's boards answer over the serial link; when false the wheels are stopped.")
def link_ok(ctx: Any) -> bool:
    latest = ctx.runtime.bus.latest(topics.LINK)
    return latest is not None and bool(latest.message.data) and latest.age <= LINK_MAX_AGE
