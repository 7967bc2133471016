"""The tutorial's viewer screenshots, taken as a user sees them: a recorded run opened in the rerun viewer.

    python docs/tools/viewer_screenshots.py [--out docs/images]

Records ``robomagellan_multi.fsm`` on ``competition_field/three_cones``
(seed 0) once, opens the recording in a headless rerun viewer (rerun's
own ``ViewerClient``: it waits for the recording to load) with the
recording's default blueprint, and saves the whole window at three
moments: 120 s (the default layout, cruising), 6 s before the end (the
final approach) and the end (what opening the recording shows). rerun
draws through Vulkan, so a machine without a GPU needs Mesa's software driver (Debian:
``mesa-vulkan-drivers``).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
RUN = ["run", "behaviours/robomagellan_multi.fsm", "--course", "competition_field/three_cones", "--quiet"]
#: (file name, the time shown: seconds from the run's start, or from its end)
SHOTS = (("viewer-default.png", "start", 120.0), ("viewer-approach.png", "end", -6.0), ("viewer-end.png", "end", 0.0))
#: a port of its own, so that a viewer already running (9876) is left alone
PORT = 9911


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "images")
    args = parser.parse_args()
    from rerun.experimental import ViewerClient

    env = dict(os.environ, PYTHONPATH=str(ROOT), CI="1")  # CI: no analytics banner from rerun
    with tempfile.TemporaryDirectory() as tmp:
        rrd = Path(tmp) / "three_cones.rrd"
        done = subprocess.run([sys.executable, "-m", "robomagellan", *RUN, "--rerun", f"save:{rrd}"], cwd=ROOT,
                              env=env, capture_output=True, text=True)
        if done.returncode != 0:
            sys.exit(f"the run failed:\n{done.stderr}")
        viewer = ViewerClient.spawn(headless=True, port=PORT, hide_welcome_screen=True)
        try:
            viewer.open(str(rrd))
            (timeline,) = viewer.get_state().recordings[0].timelines
            for name, anchor, offset in SHOTS:
                seconds = offset + (timeline.end / 1e9 if anchor == "end" else 0.0)
                viewer.set_time(timeline.name, duration=seconds, play_state="paused")
                time.sleep(2.0)  # the camera's JPEG is decoded off the painting thread
                viewer.save_screenshot(str((args.out / name).absolute()))
                print(args.out / name, f"at {seconds:.1f} s")
        finally:
            viewer.quit()


if __name__ == "__main__":
    main()
