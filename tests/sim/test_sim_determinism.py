"""Same seed, same run - bit for bit, in this process and in another with a different hash seed."""

import hashlib
import os
import subprocess
import sys
from pathlib import Path

from simkit import start

from robomagellan.executive import topics
from robomagellan.runtime.messages import Odometry, Range

ROOT = Path(__file__).resolve().parents[2]


def fingerprint(course: str, seed: int, seconds: float = 20.0) -> str:
    """A digest of the true trajectory, the contacts and the readings of a scripted drive."""
    drive = start(course, "pioneer3at", seed=seed)
    bus = drive.runtime.bus
    odom = bus.subscribe(topics.ODOM, Odometry, maxlen=10_000)
    sonar = bus.subscribe(topics.sonar_topic("us6"), Range, maxlen=10_000)
    drive.run(seconds, lambda t: (0.7, 0.4 if int(t) % 6 < 3 else -0.4))
    h = hashlib.sha256()
    for sample in drive.backend.truth.trajectory:
        h.update(repr(sample).encode())
    h.update(repr([(c.time, c.x, c.y, c.what) for c in drive.backend.world.contacts]).encode())
    h.update(repr([(m.pose, m.stamp) for m in odom.drain()]).encode())
    h.update(repr([(m.range, m.stamp) for m in sonar.drain()]).encode())
    h.update(repr(bus.latest_message(topics.GPS_FIX)).encode())
    h.update(bus.latest_message(topics.CAMERA_IMAGE).data.tobytes())
    return h.hexdigest()


COURSE = "competition_field/default"  # people walking, a real site's obstacles, all sensors


def test_two_runs_with_the_same_seed_are_identical():
    assert fingerprint(COURSE, 7) == fingerprint(COURSE, 7)
    assert fingerprint(COURSE, 7) != fingerprint(COURSE, 8)


def test_another_process_with_another_hash_seed_gives_the_same_run():
    script = ("import sys; sys.path[:0] = [sys.argv[1], sys.argv[2]]\n"
              "from test_sim_determinism import fingerprint, COURSE\n"
              "print(fingerprint(COURSE, 7))\n")
    digests = set()
    for hash_seed in ("0", "12345"):
        env = dict(os.environ, PYTHONHASHSEED=hash_seed)
        out = subprocess.run([sys.executable, "-c", script, str(ROOT), str(Path(__file__).parent)], env=env,
                             capture_output=True, text=True, check=True, cwd=ROOT)
        digests.add(out.stdout.strip().splitlines()[-1])
    assert digests == {fingerprint(COURSE, 7)}
