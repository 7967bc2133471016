"""``python -m robomagellan gps PORT[:BAUD]|FILE``: what a team runs to check a GPS receiver.

The receiver (or a log of its NMEA) goes through the robot's own GPS module,
:class:`~.gps.GpsReceiverModule`, so what is printed is what the robot would
publish on ``/gps/fix``: every epoch - its time, position, status,
satellites, HDOP and covariance, or why it is no fix - then a summary of the
sentences seen, read and refused (by reason, with an example of each), and
the diagnostics an operator would see.

A port is read on the wall clock until ``--seconds`` or Ctrl-C. A file is
played to the module as the serial line would deliver it at ``BAUD`` (10
bits a byte), on simulated time, so a long log takes a moment; its stamps
are seconds from the file's first byte. ``--json`` prints JSON Lines
instead: one object per epoch (``"type": "fix"``), then one summary
(``"type": "summary"``). Exit status: 0 when a fix was published, 1 when
none was (the summary says why), 2 for bad input (no such file or port).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import math
import os
import re
import stat
import sys
from collections import Counter
from dataclasses import dataclass, field
from typing import Any

from ..fileio import ConfigError, read_bytes
from ..runtime import Runtime
from ..runtime.messages import Diagnostic, FixStatus, NavSatFix
from .gps import Epoch, GpsReceiverModule
from .nmea import RejectKind, Rejected

#: the largest log read whole (bytes): a receiver at 115200 baud for an hour writes ~40 MB
MAX_LOG_BYTES = 256 * 1024 * 1024

EXIT_FIXES, EXIT_NO_FIX, EXIT_BAD_INPUT = 0, 1, 2
#: a file is played at this rate unless PORT:BAUD says otherwise (most receivers ship at 9600)
DEFAULT_BAUD = 9600
#: after a file's last byte the run goes on this long (s): a GGA waiting for its RMC is published (after
#: RMC_TIMEOUT), and the run ends before the receiver would be called silent (silence_timeout, 3 s)
DRAIN = 2.5

_KIND_WORDS = {RejectKind.CHECKSUM: "checksum", RejectKind.FRAMING: "framing", RejectKind.TOO_LONG: "too long",
               RejectKind.FIELD: "bad field"}


def _reason_class(rejected: Rejected) -> str:
    """A refusal's reason without the values that differ from one sentence to the next."""
    if rejected.kind is RejectKind.CHECKSUM:
        return "wrong checksum"
    reason = re.sub(r"'[^']*'", "'...'", rejected.reason)
    reason = re.sub(r"after \d+ characters", "after N characters", reason)
    return re.sub(r"character 0x[0-9a-f]{2} at position \d+", "a character", reason)


@dataclass
class CheckTap:
    """What the module publishes and refuses, kept for the report (the module's :class:`~.gps.GpsTap`)."""

    rows: list[tuple[Epoch, NavSatFix]] = field(default_factory=list)
    refusals: Counter = field(default_factory=Counter)
    examples: dict[str, Rejected] = field(default_factory=dict)
    stream: Any = None  # a file to print each epoch to as it comes (a port), or None
    as_json: bool = False

    def published(self, epoch: Epoch, fix: NavSatFix) -> None:
        self.rows.append((epoch, fix))
        if self.stream is not None:
            print(json.dumps(fix_record(epoch, fix)) if self.as_json else fix_line(epoch, fix), file=self.stream,
                  flush=True)

    def refused(self, rejected: Rejected) -> None:
        key = f"{_KIND_WORDS[rejected.kind]}: {_reason_class(rejected)}"
        self.refusals[key] += 1
        self.examples[key] = rejected


def _finite(value: float) -> float | None:
    return value if math.isfinite(value) else None


def _utc(seconds: float | None) -> str:
    if seconds is None:
        return "-"
    whole = int(seconds)
    return f"{whole // 3600:02d}:{whole // 60 % 60:02d}:{seconds % 60:05.2f}"


def fix_record(epoch: Epoch, fix: NavSatFix) -> dict[str, Any]:
    """One epoch as JSON: the published message's fields, and the receiver's satellites, HDOP and UTC."""
    record: dict[str, Any] = {
        "type": "fix", "stamp": round(fix.stamp, 6), "utc": epoch.gga.utc, "status": fix.status.name,
        "latitude": _finite(fix.latitude), "longitude": _finite(fix.longitude), "altitude": _finite(fix.altitude),
        "satellites": epoch.gga.satellites, "hdop": epoch.gga.hdop,
        "position_covariance": [_finite(v) for v in fix.position_covariance],
        "position_covariance_type": fix.position_covariance_type.name}
    if fix.status is FixStatus.NO_FIX:
        record["why"] = epoch.why_no_fix()
    return record


HEADER = (f"{'t (s)':>9}  {'UTC':<11}  {'latitude':>12}  {'longitude':>13}  {'status':<8}  {'sats':>4}  "
          f"{'HDOP':>5}  {'σE, σN, σU (m)':<17}  covariance")


def fix_line(epoch: Epoch, fix: NavSatFix) -> str:
    """One epoch as a table row (the sigmas are the square roots of the covariance's diagonal)."""
    gga = epoch.gga
    sats = "-" if gga.satellites is None else str(gga.satellites)
    hdop = "-" if gga.hdop is None else f"{gga.hdop:.2f}"
    head = f"{fix.stamp:9.2f}  {_utc(gga.utc):<11}  "
    if fix.status is FixStatus.NO_FIX:
        return head + f"{'-':>12}  {'-':>13}  {'NO_FIX':<8}  {sats:>4}  {hdop:>5}  ({epoch.why_no_fix()})"
    c = fix.position_covariance
    sigmas = "unknown" if c[0] <= 0 else ", ".join(f"{math.sqrt(v):.2f}" for v in (c[0], c[4], c[8]))
    return (head + f"{fix.latitude:12.7f}  {fix.longitude:13.7f}  {fix.status.name:<8}  {sats:>4}  {hdop:>5}  "
            f"{sigmas:<17}  {fix.position_covariance_type.name}")


def summary_record(module: GpsReceiverModule, tap: CheckTap, diagnostics: list[Diagnostic],
                   source: str) -> dict[str, Any]:
    """The sentences seen, read and refused (by reason), the epochs by status, and the diagnostics."""
    c = module.parser.counters
    statuses = Counter(fix.status.name for _, fix in tap.rows)
    why = Counter(epoch.why_no_fix() for epoch, fix in tap.rows if fix.status is FixStatus.NO_FIX)
    return {
        "type": "summary", "source": source,
        "sentences": {"seen": c.sentences + c.framing_errors + c.too_long + c.checksum_errors,
                      "read": c.sentences - c.field_errors, "gga": c.gga, "rmc": c.rmc, "other": c.ignored,
                      "other_by_address": dict(module.parser.ignored), "refused": c.rejected,
                      "refused_by_kind": {word: getattr(c, name) for name, word in (
                          ("checksum_errors", "checksum"), ("framing_errors", "framing"), ("too_long", "too long"),
                          ("field_errors", "bad field"))},
                      "refused_by_reason": [{"reason": key, "count": n, "example": str(tap.examples[key])}
                                            for key, n in tap.refusals.most_common()],
                      "longer_than_nmea_82": c.long_sentences, "bytes": c.bytes,
                      "bytes_outside_sentences": c.garbage_bytes},
        "epochs": {"total": len(tap.rows), "fixes": len(tap.rows) - statuses.get("NO_FIX", 0),
                   "by_status": dict(statuses), "no_fix_by_reason": dict(why)},
        "diagnostics": [{"stamp": round(d.stamp, 3), "level": d.level.name, "message": d.message}
                        for d in diagnostics],
    }


def summary_text(s: dict[str, Any]) -> str:
    """The summary record as a reader wants it."""
    n, e = s["sentences"], s["epochs"]
    other = ", ".join(f"{a} {k}" for a, k in sorted(n["other_by_address"].items(), key=lambda kv: -kv[1])[:6])
    kinds = ", ".join(f"{k} {v}" for k, v in n["refused_by_kind"].items() if v) or "none"
    lines = [f"{s['source']}: {n['bytes']} bytes, {n['seen']} sentences seen, {n['read']} read (GGA {n['gga']}, "
             f"RMC {n['rmc']}, other {n['other']}{': ' + other if other else ''}), {n['refused']} refused "
             f"({kinds}); {n['longer_than_nmea_82']} longer than NMEA's 82 characters (read), "
             f"{n['bytes_outside_sentences']} bytes outside sentences"]
    for r in n["refused_by_reason"]:
        lines.append(f"  refused {r['count']:>5} x {r['reason']}  e.g. {r['example']}")
    statuses = ", ".join(f"{k} {v}" for k, v in sorted(e["by_status"].items()))
    lines.append(f"epochs: {e['total']} published, {e['fixes']} fixes ({statuses or 'none'})")
    for reason, k in sorted(e["no_fix_by_reason"].items(), key=lambda kv: -kv[1]):
        lines.append(f"  no fix {k:>5} x {reason}")
    lines.append("diagnostics:" if s["diagnostics"] else "diagnostics: none")
    for d in s["diagnostics"]:
        lines.append(f"  {d['stamp']:9.2f}  {d['level'].lower():<5}  {d['message']}")
    return "\n".join(lines) + "\n"


class LogReplay:
    """A log of NMEA played to the module's opener as a serial line delivers it: line by line, at the baud rate."""

    def __init__(self, data: bytes) -> None:
        self.data = data
        self.finished = asyncio.Event()
        self._task: asyncio.Task | None = None

    async def open(self, port: str, baudrate: int, protocol: asyncio.Protocol) -> "_ReplayTransport":
        transport = _ReplayTransport()
        self._task = asyncio.ensure_future(self._play(protocol, transport, baudrate))
        return transport

    async def _play(self, protocol: asyncio.Protocol, transport: "_ReplayTransport", baudrate: int) -> None:
        seconds_per_byte = 10.0 / baudrate  # 8N1: a start and a stop bit
        for line in self.data.splitlines(keepends=True):
            if transport.closed:
                break
            await asyncio.sleep(len(line) * seconds_per_byte)
            protocol.data_received(line)
        self.finished.set()


class _ReplayTransport:
    """The transport of a replayed log: the module writes nothing to a receiver."""

    def __init__(self) -> None:
        self.closed = False

    def write(self, data: bytes) -> None:
        pass

    def close(self) -> None:
        self.closed = True

    def is_closing(self) -> bool:
        return self.closed

    def get_write_buffer_size(self) -> int:
        return 0


def _source(text: str) -> tuple[str, int | None, bool]:
    """(path or port, baud or None, is a file); raises ValueError with the user's message."""
    from ..arguments import serial_port_argument

    if os.path.isfile(text):
        return text, None, True
    path, baud = serial_port_argument(text, "/dev/ttyUSB0:4800")
    if os.path.isfile(path):
        return path, baud, True
    if "://" in path:
        return path, baud, False
    try:
        mode = os.stat(path).st_mode
    except FileNotFoundError:
        if path.startswith("/dev/"):
            raise ValueError(f"{path}: serial port does not exist (is the receiver plugged in? look for it with: "
                             "ls /dev/ttyUSB* /dev/ttyACM* /dev/serial*)") from None
        raise ValueError(f"{path}: no such file (give an NMEA log, or the receiver's serial port)") from None
    if stat.S_ISDIR(mode):
        raise ValueError(f"{path}: is a folder, not an NMEA log or a serial port")
    if not stat.S_ISCHR(mode):  # a FIFO, a socket: reading it as a log or opening it as a port would block
        raise ValueError(f"{path}: is neither an NMEA log (a regular file) nor a serial port (a character device)")
    return path, baud, False


def check(source: str, baud: int | None, is_file: bool, *, seconds: float | None, as_json: bool,
          out: Any = None) -> tuple[int, dict[str, Any], list[tuple[Epoch, NavSatFix]]]:
    """Run the receiver (or the log) through the GPS module and print to ``out`` (stdout); the exit status,
    the summary record and every epoch as published."""
    out = sys.stdout if out is None else out
    data = read_bytes(source, "NMEA log", MAX_LOG_BYTES) if is_file else b""
    replay = LogReplay(data) if is_file else None
    tap = CheckTap(stream=None if is_file else out, as_json=as_json)
    runtime = Runtime(seed=0, simulated=is_file)
    params: dict[str, Any] = {"port": source, "baudrate": baud or DEFAULT_BAUD}
    module = runtime.add_module(GpsReceiverModule, tap=tap, **params,
                                **({"opener": replay.open} if replay is not None else {}))
    diagnostics: list[Diagnostic] = []
    runtime.bus.listen("/diagnostics", Diagnostic, lambda d: diagnostics.append(d) if d.name == "gps" else None)
    if not as_json and not is_file:
        print(HEADER, file=out, flush=True)

    async def main(rt: Runtime) -> None:
        if replay is None:
            await rt.clock.sleep(math.inf if seconds is None else seconds)
            return
        await replay.finished.wait()
        await rt.clock.sleep(DRAIN)

    interrupted = False
    try:
        runtime.run(main, until=seconds if is_file else None)
    except KeyboardInterrupt:
        interrupted = True
    if is_file:
        if as_json:
            for epoch, fix in tap.rows:
                print(json.dumps(fix_record(epoch, fix)), file=out)
        else:
            print(HEADER, file=out)
            for epoch, fix in tap.rows:
                print(fix_line(epoch, fix), file=out)
    summary = summary_record(module, tap, diagnostics, source)
    summary["interrupted"] = interrupted
    print(json.dumps(summary) if as_json else summary_text(summary), file=out, end="\n" if as_json else "")
    return (EXIT_FIXES if summary["epochs"]["fixes"] else EXIT_NO_FIX), summary, tap.rows


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.description = (
        "Check a GPS receiver, or a log of its NMEA, through the robot's own GPS module: every epoch as it would "
        "be published on /gps/fix (time, position, status, satellites, HDOP, covariance - or why it is no fix), "
        "then the sentences seen, read and refused by reason, and the diagnostics. A port is read until "
        "--seconds or Ctrl-C; a file is played as the serial line would deliver it at BAUD (default 9600). "
        "Exit 0 when a fix was published, 1 when none was, 2 for bad input.")
    parser.add_argument("source", metavar="PORT[:BAUD]|FILE",
                        help="the receiver's serial port (e.g. /dev/ttyUSB0:4800; default 9600 baud), or a log of "
                             "its NMEA (FILE[:BAUD] plays it at that rate)")
    parser.add_argument("--json", action="store_true", help="JSON Lines: one object per epoch, then the summary")
    from ..arguments import positive_number

    parser.add_argument("--seconds", type=positive_number, metavar="S",
                        help="stop after S seconds (default: a port until Ctrl-C, a file to its end)")


def main(args: argparse.Namespace) -> int:
    try:
        source, baud, is_file = _source(args.source)
    except (ValueError, argparse.ArgumentTypeError) as exc:
        print(exc, file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        status, _, _ = check(source, baud, is_file, seconds=args.seconds, as_json=args.json)
    except OSError as exc:
        print(f"{source}: cannot be read: {exc.strerror}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except ConfigError as exc:
        print(exc, file=sys.stderr)
        return EXIT_BAD_INPUT
    return status
