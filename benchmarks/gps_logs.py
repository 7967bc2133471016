"""Real receivers' NMEA through the robot's GPS module, against pynmea2 as an independent reference.

    python benchmarks/gps_logs.py                       # ../shared/real-logs/nmea/*.log
    python benchmarks/gps_logs.py --logs DIR --no-pty

Every log is played through ``python -m robomagellan gps FILE`` (the robot's
own GPS module, at 9600 baud on simulated time) and read again, line by
line, by pynmea2 (``pip install -e '.[bench]'``). The reference's fixes are
pynmea2's GGA with a checksum it verifies, a fix quality that is a
measurement (1-5, 9) and a position; each is looked for among the fixes the
module published (same UTC time, within 1e-6 degrees). pynmea2 is given the
text from the last '$' of each line, as the module's own framing would.

Printed per log and in total: the reference's fixes, the ones published, the
ones missing by the module's reason (0 satellites and an RMC that says "not
valid" are no fix by design, see hardware/gps.py), and fixes published that
no verified sentence backs (a bad checksum let through: must be 0). Then the
MT3339 log (the Adafruit Ultimate GPS) is written into a real pseudo-terminal
at 9600 baud and read by the module on the wall clock, as on the robot: every
fix must come through, with no warning or error. Goals: >= 99 % of the
reference's fixes, 0 from bad checksums, the MT3339's all, no false diagnostic.
"""

from __future__ import annotations

import argparse
import io
import math
import os
import sys
import tempfile
import threading
import time
import tty
from dataclasses import dataclass, field
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import logging  # noqa: E402

import pynmea2  # noqa: E402  (the bench extra)

from robomagellan.hardware.gps import GpsReceiverModule  # noqa: E402
from robomagellan.hardware.gps_check import CheckTap, check  # noqa: E402
from robomagellan.runtime import Runtime  # noqa: E402
from robomagellan.runtime.messages import Diagnostic, FixStatus, Level  # noqa: E402

#: the shared folder beside the project (a worktree sits one level deeper)
LOGS = next((p / "shared" / "real-logs" / "nmea" for p in (ROOT.parent, ROOT.parents[1])
             if (p / "shared" / "real-logs" / "nmea").is_dir()), ROOT.parent / "shared" / "real-logs" / "nmea")
MEASURED = {1, 2, 3, 4, 5, 9}  # GGA qualities that are a measurement (6 estimated, 7 manual, 8 simulation)


@dataclass
class Reference:
    """pynmea2's view of one log."""

    fixes: dict[tuple[float, float, float], str] = field(default_factory=dict)  # key -> the sentence
    verified_gga: set[tuple[float, float, float]] = field(default_factory=set)  # every GGA with a right checksum


def _key(utc: float | None, lat: float, lon: float) -> tuple[float, float, float]:
    return (round(utc or -1.0, 3), round(lat, 6), round(lon, 6))


def _seconds(t) -> float | None:
    return None if t is None else t.hour * 3600 + t.minute * 60 + t.second + t.microsecond / 1e6


def reference(path: Path) -> Reference:
    ref = Reference()
    for raw in path.read_bytes().splitlines():
        start = raw.rfind(b"$")
        if start < 0:
            continue
        text = raw[start:].decode("ascii", "replace").strip()
        try:
            msg = pynmea2.parse(text, check=True)
        except (pynmea2.ParseError, pynmea2.ChecksumError, ValueError, AttributeError, TypeError):
            continue
        if not isinstance(msg, pynmea2.GGA):
            continue
        try:
            quality = int(msg.gps_qual) if msg.gps_qual not in (None, "") else 0
            lat, lon = msg.latitude, msg.longitude
        except (ValueError, TypeError):
            continue
        if not (msg.lat and msg.lon):
            continue
        key = _key(_seconds(msg.timestamp), lat, lon)
        ref.verified_gga.add(key)
        if quality in MEASURED:
            ref.fixes[key] = text
    return ref


@dataclass
class LogResult:
    name: str
    reference: int
    published: int
    found: int
    missing: dict[str, int]
    unbacked: int


def compare(path: Path) -> LogResult:
    ref = reference(path)
    _, _, rows = check(str(path), None, True, seconds=None, as_json=True, out=io.StringIO())
    published = {_key(e.gga.utc, f.latitude, f.longitude): (e, f) for e, f in rows if f.status is not FixStatus.NO_FIX}
    # every epoch the module made of a GGA, fix or not, by the reference's key
    epochs = {_key(e.gga.utc, e.gga.latitude, e.gga.longitude): e for e, _ in rows if e.gga.latitude is not None}
    missing: dict[str, int] = {}
    for key in ref.fixes:
        if key in published:
            continue
        epoch = epochs.get(key)
        why = "never published (a sentence refused?)" if epoch is None else epoch.why_no_fix()
        missing[why] = missing.get(why, 0) + 1
    unbacked = sum(key not in ref.verified_gga for key in published)
    return LogResult(path.name, len(ref.fixes), len(published), len(ref.fixes) - sum(missing.values()), missing,
                     unbacked)


def _by_design(why: str) -> bool:
    return why.startswith(("0 satellites", "RMC status V", "RMC mode N"))


# The MT3339 on a pseudo-terminal ----------------------------------------------


class _PtyWriter(threading.Thread):
    """Writes a log into a pty's master at ``baud`` (10 bits a byte), line by line, as a receiver would."""

    def __init__(self, master: int, data: bytes, baud: int) -> None:
        super().__init__(daemon=True)
        self.master, self.data, self.baud = master, data, baud
        self.done = threading.Event()

    def run(self) -> None:
        for line in self.data.splitlines(keepends=True):
            time.sleep(len(line) * 10.0 / self.baud)
            os.write(self.master, line)
        self.done.set()


def mt3339_on_a_pty(path: Path, baud: int = 9600) -> tuple[int, int, list[Diagnostic]]:
    """(the reference's fixes, the fixes published, the module's diagnostics) for the log written into a pty."""
    master, slave = os.openpty()
    tty.setraw(slave)
    link = Path(tempfile.mkdtemp()) / "ttyGPS"
    link.symlink_to(os.ttyname(slave))
    writer = _PtyWriter(master, path.read_bytes(), baud)
    tap = CheckTap()
    runtime = Runtime(simulated=False)
    runtime.add_module(GpsReceiverModule, tap=tap, port=str(link), baudrate=baud)
    diagnostics: list[Diagnostic] = []
    runtime.bus.listen("/diagnostics", Diagnostic, lambda d: diagnostics.append(d) if d.name == "gps" else None)

    async def main(rt: Runtime) -> None:
        await rt.clock.sleep(0.3)  # the module opens the port
        writer.start()
        while not writer.done.is_set():
            await rt.clock.sleep(0.1)
        await rt.clock.sleep(2.5)  # the last epoch's RMC wait

    try:
        runtime.run(main)
    finally:
        os.close(master)
        os.close(slave)
        link.unlink()
    fixes = sum(f.status is not FixStatus.NO_FIX for _, f in tap.rows)
    return len(reference(path).fixes), fixes, diagnostics


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--logs", type=Path, default=LOGS, help="a folder of *.log (default %(default)s)")
    parser.add_argument("--no-pty", action="store_true", help="skip the MT3339 on a pseudo-terminal")
    args = parser.parse_args()
    logging.getLogger("robomagellan").setLevel(logging.CRITICAL)  # the diagnostics are counted, not printed
    logs = sorted(args.logs.glob("*.log"))
    if not logs:
        print(f"no *.log in {args.logs}", file=sys.stderr)
        return 2
    results = [compare(p) for p in logs]
    print(f"{'log':<34} {'pynmea2':>7} {'ours':>6} {'found':>6} {'%':>6} {'unbacked':>8}  missing (why)")
    for r in results:
        pct = 100.0 * r.found / r.reference if r.reference else math.nan
        why = "; ".join(f"{n} {w}" for w, n in sorted(r.missing.items(), key=lambda kv: -kv[1]))
        print(f"{r.name:<34} {r.reference:>7} {r.published:>6} {r.found:>6} {pct:>6.1f} {r.unbacked:>8}  {why}")
    total = sum(r.reference for r in results)
    found = sum(r.found for r in results)
    unbacked = sum(r.unbacked for r in results)
    design = sum(n for r in results for w, n in r.missing.items() if _by_design(w))
    print(f"{'all ' + str(len(results)) + ' logs':<34} {total:>7} {sum(r.published for r in results):>6} "
          f"{found:>6} {100.0 * found / total:>6.2f} {unbacked:>8}")
    print(f"found {found} of pynmea2's {total} fixes ({100.0 * found / total:.2f} %; goal >= 99 %); "
          f"{design} missing by design (0 satellites, RMC not valid), {total - found - design} otherwise; "
          f"{unbacked} published without a verified sentence (goal 0)")
    ok = found >= 0.99 * total and unbacked == 0
    if not args.no_pty:
        mt3339 = args.logs / "mt3339.log"
        expected, got, diagnostics = mt3339_on_a_pty(mt3339)
        false = [d for d in diagnostics if d.level is not Level.OK]
        print(f"mt3339.log on a pty at 9600 baud, wall clock: {got} of {expected} fixes published; "
              f"{len(false)} warnings or errors" + "".join(f"\n  {d.level.name}: {d.message}" for d in false))
        ok = ok and got == expected and not false
    print("goals met" if ok else "GOALS NOT MET")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
