"""Helpers for simulator tests: small synthetic sites (a flat field, walls where a test puts them) and scripted drives."""

from __future__ import annotations

import math
import hashlib
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from robomagellan.executive import topics
from robomagellan.geo.geodesy import LocalFrame
from robomagellan.runtime import Runtime
from robomagellan.runtime.messages import Image, Odometry, Range, Twist

RES = 0.2
BOTTOM_LEFT = (37.6583, -121.888)


def message(bus, topic: str):
    """The latest message on ``topic``, None before the first."""
    latest = bus.latest(topic)
    return None if latest is None else latest.message


def age(bus, topic: str) -> float:
    """How old the latest reading on ``topic`` is (inf before the first)."""
    latest = bus.latest(topic)
    return math.inf if latest is None else latest.age


def write_site(directory: Path, width_m: float = 40.0, height_m: float = 20.0,
               walls: tuple[tuple[float, float, float, float], ...] = ()) -> Path:
    """A white map with black rectangles ``(x0, y0, x1, y1)`` metres; returns its map.yaml."""
    directory.mkdir(parents=True, exist_ok=True)
    w, h = int(round(width_m / RES)), int(round(height_m / RES))
    img = np.full((h, w), 255, np.uint8)
    for x0, y0, x1, y1 in walls:
        img[h - int(round(y1 / RES)):h - int(round(y0 / RES)), int(round(x0 / RES)):int(round(x1 / RES))] = 0
    cv2.imwrite(str(directory / "map.png"), img)
    frame = LocalFrame(*BOTTOM_LEFT)
    corners = {"bottom_left": BOTTOM_LEFT, "bottom_right": frame.to_lat_lon(width_m, 0.0),
               "top_left": frame.to_lat_lon(0.0, height_m), "top_right": frame.to_lat_lon(width_m, height_m)}
    text = (f"image: map.png\nresolution: {RES}\norigin: [0.0, 0.0, 0.0]\nnegate: 0\n"
            "occupied_thresh: 0.65\nfree_thresh: 0.196\ngeo:\n"
            + "".join(f"  {k}: [{lat!r}, {lon!r}]\n" for k, (lat, lon) in corners.items()))
    (directory / "map.yaml").write_text(text)
    return directory / "map.yaml"


def write_course(directory: Path, body: str, walls=(), width_m: float = 40.0, height_m: float = 20.0) -> Path:
    """A site in ``directory`` and a course (map coordinates) in ``directory/courses/test/world.yaml``."""
    write_site(directory, width_m, height_m, walls)
    course = directory / "courses" / "test"
    course.mkdir(parents=True, exist_ok=True)
    (course / "world.yaml").write_text("coordinates: map\n" + body)
    return course / "world.yaml"


OPEN_FIELD = """
start: {x: 5.0, y: 10.0, heading: 90}
cones:
  - {name: final, x: 38.0, y: 18.0, final: true}
"""


@dataclass
class Drive:
    """A run of the backend under a scripted /cmd_vel, with what the test wants recorded."""

    backend: "SimBackend"  # noqa: F821 - imported where a drive starts
    runtime: Runtime
    samples: dict[str, list] = field(default_factory=dict)

    def run(self, seconds: float, command: Callable[[float], tuple[float, float] | None],
            probes: dict[str, Callable[["Drive", float], object]] | None = None, rate: float = 20.0) -> "Drive":
        """Publish ``command(t)`` (None = publish nothing) at ``rate`` Hz for ``seconds``; sample probes."""
        pub = self.runtime.bus.advertise(topics.CMD_VEL, Twist)
        probes = probes or {}
        for name in probes:
            self.samples.setdefault(name, [])

        async def main(rt: Runtime) -> None:
            async for t in rt.clock.rate(rate):
                if t > seconds + 1e-9:
                    return
                cmd = command(t)
                if cmd is not None:
                    pub.publish(Twist(linear=cmd[0], angular=cmd[1], stamp=t))
                for name, probe in probes.items():
                    self.samples[name].append((t, probe(self, t)))

        self.runtime.run(main)
        return self


def start(course, robot: str = "pioneer3at", seed: int = 1, **options) -> Drive:
    """A backend for ``course`` installed on a fresh runtime, ready to ``run``."""
    from robomagellan.sim.backend import SimBackend

    backend = SimBackend(course, robot, **options)
    runtime = Runtime(seed=seed)
    backend.install(runtime)
    return Drive(backend, runtime)


def speed(drive: Drive) -> float:
    forward, _, _ = drive.backend.world.body_twist()
    return abs(forward)


def heading_error(a: float, b: float) -> float:
    return abs((a - b + math.pi) % (2 * math.pi) - math.pi)


def at(samples: list[tuple[float, object]], t: float):
    """The probe's value at the sample nearest to time ``t``."""
    return min(samples, key=lambda s: abs(s[0] - t))[1]


def fingerprint(course: str, seed: int, seconds: float = 20.0) -> str:
    """A digest of the true trajectory, the contacts and the readings of a scripted drive."""
    drive = start(course, "pioneer3at", seed=seed)
    bus = drive.runtime.bus
    odom = bus.subscribe(topics.ODOM, Odometry, maxlen=10_000)
    sonar = bus.subscribe(topics.sonar_topic("us6"), Range, maxlen=10_000)
    bus.subscribe(topics.CAMERA_IMAGE, Image, maxlen=1)  # frames are rendered for subscribers only
    drive.run(seconds, lambda t: (0.7, 0.4 if int(t) % 6 < 3 else -0.4))
    h = hashlib.sha256()
    for sample in drive.backend.truth.trajectory:
        h.update(repr(sample).encode())
    h.update(repr([(c.time, c.x, c.y, c.what) for c in drive.backend.world.contacts]).encode())
    h.update(repr([(m.pose, m.stamp) for m in odom.drain()]).encode())
    h.update(repr([(m.range, m.stamp) for m in sonar.drain()]).encode())
    h.update(repr(bus.latest(topics.GPS_FIX).message).encode())
    h.update(bus.latest(topics.CAMERA_IMAGE).message.data.tobytes())
    return h.hexdigest()
