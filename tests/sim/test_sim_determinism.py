"""Same seed, same run - bit for bit, in this process and in another with a different hash seed."""

import os
import subprocess
import sys
from pathlib import Path

from .simkit import fingerprint

ROOT = Path(__file__).resolve().parents[2]
SIMKIT = Path(__file__).with_name("simkit.py")

COURSE = "competition_field/default"  # people walking, a real site's obstacles, all sensors


def test_two_runs_with_the_same_seed_are_identical():
    assert fingerprint(COURSE, 7) == fingerprint(COURSE, 7)
    assert fingerprint(COURSE, 7) != fingerprint(COURSE, 8)


def test_another_process_with_another_hash_seed_gives_the_same_run():
    script = ("import importlib.util, sys\n"
              "sys.path.insert(0, sys.argv[1])\n"
              "spec = importlib.util.spec_from_file_location('simkit', sys.argv[2])\n"
              "simkit = sys.modules['simkit'] = importlib.util.module_from_spec(spec)\n"
              "spec.loader.exec_module(simkit)\n"
              f"print(simkit.fingerprint({COURSE!r}, 7))\n")
    digests = set()
    for hash_seed in ("0", "12345"):
        env = dict(os.environ, PYTHONHASHSEED=hash_seed)
        out = subprocess.run([sys.executable, "-c", script, str(ROOT), str(SIMKIT)], env=env,
                             capture_output=True, text=True, check=True, cwd=ROOT)
        digests.add(out.stdout.strip().splitlines()[-1])
    assert digests == {fingerprint(COURSE, 7)}
