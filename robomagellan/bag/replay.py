"""The replay backend: a bag's readings as the executive level, on the virtual clock.

``python -m robomagellan replay LOG`` installs this in place of the
simulator or the boards. It publishes what the bag recorded on the
executive topics (``/odom``, ``/imu``, ``/gps/fix``, the sonars, the camera,
the panel), each message at the instant it was logged, as fast as the CPU
allows (or paced with ``--realtime``); the functional modules and the
behaviour run on them exactly as they would on the robot. Open loop: the
commands they produce are not applied to anything (the bag already holds
what the robot did), they are compared with the commands the bag recorded
(:class:`ReplayComparison`), and so are the localization's track and the
state machine's decisions when the bag holds them (the project's own bags).
"""

from __future__ import annotations

import functools
import json
import math
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..executive import topics
from ..executive.backend import GroundTruth, SiteMap
from ..fileio import ConfigError
from ..robot import RobotProfile, load_robot
from ..runtime import Runtime
from ..runtime.messages import ConeDetection, Odometry, Transition, Twist
from ..runtime.messages import Path as PathMsg
from ..runtime.module import Module
from .mapping import TopicMap
from .reader import INPUT_TOPICS, BagError, BagFile, Reading, plan_topics, readings

#: why a replay stops by itself (the runtime's stop reason)
END_OF_BAG = "end of the bag"
#: how far apart two commands may be and still be the same command (m/s, rad/s)
COMMAND_TOLERANCE = 1e-9
#: the outputs a replay compares with what the bag recorded
COMPARED = (topics.CMD_VEL, topics.ODOM_FILTERED, topics.FSM_TRANSITION, topics.ROUTE, topics.CONE)


@dataclass
class Recorded:
    """What the bag says the robot's software did (the project's own bags): its outputs, by topic."""

    commands: list[Twist] = field(default_factory=list)
    command_times: list[float] = field(default_factory=list)
    track: list[tuple[float, Odometry]] = field(default_factory=list)
    transitions: list[Transition] = field(default_factory=list)
    routes: list[tuple[float, PathMsg]] = field(default_factory=list)
    cones: list[tuple[float, ConeDetection]] = field(default_factory=list)

    def keep(self, reading: Reading) -> None:
        m, t = reading.message, reading.time
        if reading.topic == topics.CMD_VEL:
            self.commands.append(m)
            self.command_times.append(t)
        elif reading.topic == topics.ODOM_FILTERED:
            self.track.append((t, m))
        elif reading.topic == topics.FSM_TRANSITION:
            self.transitions.append(m)
        elif reading.topic == topics.ROUTE:
            self.routes.append((t, m))
        elif reading.topic == topics.CONE:
            self.cones.append((t, m))


class ReplayModule(Module):
    """Publishes a bag's readings on the bus at the times they were logged; stops the run at the bag's end."""

    name = "replay"
    description = "publishes a recorded bag's sensor readings on the executive topics"
    enabled_at_start = True

    def __init__(self, runtime: Runtime, *, source: Iterator[Reading], recorded: Recorded,
                 **params: Any) -> None:
        super().__init__(runtime, **params)
        self._source = source
        self.recorded = recorded
        self.published: dict[str, int] = {}
        self.last_time = 0.0
        self.finished = False
        self.error: str | None = None
        self._publishers: dict[str, Any] = {}

    def _publisher(self, topic: str, message: Any) -> Any:
        pub = self._publishers.get(topic)
        if pub is None:
            pub = self._publishers[topic] = self.bus.advertise(topic, type(message))
        return pub

    async def run(self) -> None:
        clock = self.clock
        # At an instant, a backend's readings come after the modules' ticks (the simulator's physics, like
        # this task, sleeps after the modules did): so at the start too, once they have all taken their first.
        await clock.sleep(0)
        try:
            for reading in self._source:
                if reading.topic not in INPUT_TOPICS:
                    self.recorded.keep(reading)
                    continue
                if reading.time > clock.now():
                    await clock.sleep_until(reading.time)
                self._publisher(reading.topic, reading.message).publish(reading.message)
                self.published[reading.topic] = self.published.get(reading.topic, 0) + 1
                self.last_time = reading.time
        except BagError as exc:
            self.error = str(exc)
        self.finished = True
        # the modules react to the last readings (one tick of the slowest loop) before the run ends
        await clock.sleep(0.1)
        self.runtime.stop(END_OF_BAG)


class ReplayComparison:
    """Listens to the replayed outputs (passively) and compares them with the recorded ones."""

    def __init__(self, runtime: Runtime) -> None:
        self.commands: list[tuple[float, Twist]] = []
        self.track: list[tuple[float, Odometry]] = []
        self.transitions: list[Transition] = []
        self.routes: list[tuple[float, PathMsg]] = []
        self.cones: list[tuple[float, ConeDetection]] = []
        bus, clock = runtime.bus, runtime.clock
        self._unlisten = [
            bus.listen(topics.CMD_VEL, Twist, lambda m: self.commands.append((clock.now(), m)), passive=True),
            bus.listen(topics.ODOM_FILTERED, Odometry, lambda m: self.track.append((clock.now(), m)), passive=True),
            bus.listen(topics.FSM_TRANSITION, Transition, self.transitions.append, passive=True),
            bus.listen(topics.ROUTE, PathMsg, lambda m: self.routes.append((clock.now(), m)), passive=True),
            bus.listen(topics.CONE, ConeDetection, lambda m: self.cones.append((clock.now(), m)), passive=True),
        ]

    def close(self) -> None:
        for unlisten in self._unlisten:
            unlisten()


def command_differences(recorded: Recorded, replayed: list[tuple[float, Twist]],
                        tolerance: float = COMMAND_TOLERANCE) -> dict[str, Any]:
    """Where the replayed /cmd_vel differs from the recorded one: compared, differing, the spans and the worst.

    Commands are compared instant by instant, in the order they were published
    within an instant (the arbiter publishes at its tick and again when a
    request comes); a foreign bag's commands, at other instants, are compared
    with the replayed one nearest in time (within a tick).
    """
    mine: dict[float, list[Twist]] = {}
    for t, m in replayed:
        mine.setdefault(t, []).append(m)
    times = sorted(mine)
    seen: dict[float, int] = {}
    spans: list[list[float]] = []
    compared = differing = missing = 0
    worst = 0.0
    for t, rec in zip(recorded.command_times, recorded.commands):
        k = seen.get(t, 0)
        seen[t] = k + 1
        at = mine.get(t)
        if at is None and times:
            nearest = _nearest(times, t)
            at = mine[nearest] if abs(nearest - t) <= 0.05 else None
        if at is None:
            missing += 1
            continue
        other = at[min(k, len(at) - 1)]
        compared += 1
        diff = max(abs(other.linear - rec.linear), abs(other.angular - rec.angular))
        if diff > tolerance:
            differing += 1
            worst = max(worst, diff)
            if spans and t - spans[-1][1] <= 0.11:
                spans[-1][1] = t
            else:
                spans.append([t, t])
    return {"recorded": len(recorded.commands), "replayed": len(replayed), "compared": compared,
            "differing": differing, "missing": missing, "largest_difference": worst,
            "differ_at": [{"from": round(a, 3), "to": round(b, 3)} for a, b in spans]}


def _nearest(times: list[float], t: float) -> float:
    import bisect

    i = bisect.bisect_left(times, t)
    return min((times[j] for j in (i - 1, i) if 0 <= j < len(times)), key=lambda s: abs(s - t))


def track_differences(recorded: list[tuple[float, Odometry]], replayed: list[tuple[float, Odometry]]) -> dict[str, Any]:
    """The replayed localization track against the recorded one, tick for tick (same instants)."""
    mine = {t: m for t, m in replayed}
    same = worst = 0.0
    compared = 0
    for t, rec in recorded:
        m = mine.get(t)
        if m is None:
            continue
        compared += 1
        d = math.hypot(m.pose.x - rec.pose.x, m.pose.y - rec.pose.y)
        worst = max(worst, d)
        same += m == rec
    return {"compared": compared, "identical": int(same), "largest_distance_m": worst}


class ReplayBackend:
    """The :class:`~robomagellan.executive.backend.Backend` that plays a bag (implements that protocol).

    ``bag`` is opened with :func:`.reader.open_bag`; ``mapping`` names a
    foreign bag's topics. Runs on the virtual clock (``simulated``).
    """

    name = "replay"
    simulated = True
    #: a recording has no ground truth, and no course file of its own
    course_file = None

    def __init__(self, bag: BagFile, mapping: TopicMap | None = None) -> None:
        self.bag = bag
        self.mapping = mapping
        self.plan = plan_topics(bag, mapping)  # raises BagError before anything runs
        self.recorded = Recorded()
        self.module: ReplayModule | None = None
        self.comparison: ReplayComparison | None = None
        self._run = bag.metadata

    @functools.cached_property
    def robot(self) -> RobotProfile | None:
        """The recorded robot's profile when the bag says which (the modules take its size and mounts)."""
        name = self._run.get("robot_name")
        if not name:
            return None
        try:
            return load_robot(name)
        except ConfigError:
            return None

    @property
    def camera(self) -> bool:
        """Whether the bag holds camera frames to publish."""
        return any(converter.target == topics.CAMERA_IMAGE for converter in self.plan.values())

    @property
    def course_name(self) -> str | None:
        return self._run.get("course") or None

    def install(self, runtime: Runtime) -> None:
        if not runtime.simulated:
            raise ValueError("a replay runs on the virtual clock: create the runtime with simulated=True")
        self.module = runtime.add_module(ReplayModule, source=readings(self.bag, self.mapping), recorded=self.recorded)
        self.comparison = ReplayComparison(runtime)

    def course_variables(self) -> dict[str, Any]:
        """What the recorded course announced (the project's own bags), so a behaviour finds its cones."""
        try:
            return dict(json.loads(self._run.get("course_variables", "{}")))
        except ValueError:
            return {}

    def site(self) -> SiteMap:
        path = self._run.get("map")
        return SiteMap(Path(path) if path and Path(path).exists() else None)

    def ground_truth(self) -> GroundTruth | None:
        return None  # a recording has no ground truth

    def summary(self) -> dict[str, Any]:
        """What was replayed and how the replayed outputs compare with the recorded ones (no ground truth)."""
        module, comparison = self.module, self.comparison
        out: dict[str, Any] = {"bag": str(self.bag.path), "bag_kind": self.bag.kind,
                               "bag_duration_s": self.bag.duration}
        if module is None or comparison is None:
            return out
        out["replayed"] = dict(sorted(module.published.items()))
        out["replayed_until_s"] = module.last_time
        if self.bag.broken:
            out["broken"] = self.bag.broken
        if module.error:
            out["error"] = module.error
        rec = self.recorded
        if rec.commands:
            out["commands"] = command_differences(rec, comparison.commands)
        if rec.track:
            out["track"] = track_differences(rec.track, comparison.track)
        if rec.transitions or self.bag.own:
            out["decisions"] = decision_differences(rec.transitions, comparison.transitions)
        return out


def decision_differences(recorded: list[Transition], replayed: list[Transition]) -> dict[str, Any]:
    """The state machine's transitions, recorded and replayed: the same ones at the same instants, or the first
    that differs."""
    first = None
    for k, (a, b) in enumerate(zip(recorded, replayed)):
        if (a.source, a.target, a.stamp) != (b.source, b.target, b.stamp):
            first = k
            break
    if first is None and len(recorded) != len(replayed):
        first = min(len(recorded), len(replayed))
    out: dict[str, Any] = {"recorded": len(recorded), "replayed": len(replayed), "same": first is None}
    if first is not None:
        def show(ts: list[Transition]) -> str | None:
            return f"{ts[first].source} -> {ts[first].target} at {ts[first].stamp:.2f} s" if first < len(ts) else None

        out["first_difference"] = {"index": first, "recorded": show(recorded), "replayed": show(replayed)}
    return out
