"""``python -m robomagellan gps``: a receiver's log through the robot's GPS module, as a team checks one.

The logs are written here, sentence by sentence (checksums by the test's
XOR), in the shapes real receivers send.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from robomagellan import cli

from .nmea_stand_in import sentence


def _log(tmp_path: Path, *sentences: bytes, name: str = "receiver.log") -> Path:
    path = tmp_path / name
    path.write_bytes(b"# a comment line, as gpsd's logs begin\n" + b"".join(sentences))
    return path


def _epoch(k: int, quality: int = 2, status: str = "A") -> bytes:
    t = f"1200{k:02d}.000"
    return (sentence(f"GPGGA,{t},4404.1306,N,12118.8515,W,{quality},10,0.98,1127.7,M,-19.6,M,0000,0000")
            + sentence(f"GPRMC,{t},{status},4404.1306,N,12118.8515,W,0.03,225.97,130415,,,D"))


def test_a_log_prints_every_fix_as_published_then_the_summary(tmp_path: Path, capsys) -> None:
    log = _log(tmp_path, *(_epoch(k) for k in range(5)), sentence("GPGGA,120005.000,44x4.1,N", "00"),
               _epoch(6, quality=0, status="V"))
    assert cli.main(["gps", str(log)]) == 0
    out = capsys.readouterr().out.splitlines()
    rows = [line for line in out if len(line.split()) > 1 and line.split()[1].count(":") == 2]
    assert len(rows) == 6
    first = rows[0].split()
    # stamp, UTC, latitude, longitude, status, satellites, HDOP, the three sigmas, the covariance type
    assert first[1:8] == ["12:00:00.00", "44.0688433", "-121.3141917", "SBAS_FIX", "10", "0.98", "2.06,"]
    assert first[-1] == "APPROXIMATED"  # sigma E = 0.98 x 2.1 (the default uere) = 2.06 m
    assert rows[-1].split()[4] == "NO_FIX" and rows[-1].endswith("(fix quality 0 (no fix))")
    summary = "\n".join(out)
    assert "13 sentences seen, 12 read (GGA 6, RMC 6, other 0), 1 refused (checksum 1)" in summary
    assert "6 longer than NMEA's 82 characters (read)" in summary  # the GGA, of 84 characters
    assert "refused     1 x checksum: wrong checksum  e.g. checksum" in summary
    assert "epochs: 6 published, 5 fixes (NO_FIX 1, SBAS_FIX 5)" in summary
    assert "no fix     1 x fix quality 0 (no fix)" in summary
    assert f"fix on {log}: 10 satellites, HDOP 0.98 (differential)" in summary
    assert "no GGA" not in summary and "silent" not in summary  # the log's end is not the receiver's


def test_json_lines_give_one_object_per_epoch_then_the_summary(tmp_path: Path, capsys) -> None:
    log = _log(tmp_path, *(_epoch(k) for k in range(3)), _epoch(3, status="V"))
    assert cli.main(["gps", str(log), "--json"]) == 0
    records = [json.loads(line) for line in capsys.readouterr().out.splitlines()]
    fixes, summary = records[:-1], records[-1]
    assert [r["type"] for r in fixes] == ["fix"] * 4 and summary["type"] == "summary"
    assert fixes[0]["status"] == "SBAS_FIX" and fixes[0]["utc"] == 43200.0
    assert fixes[0]["position_covariance"][0] == pytest.approx((0.98 * 2.1) ** 2)
    assert fixes[0]["position_covariance_type"] == "APPROXIMATED"
    assert fixes[3]["status"] == "NO_FIX" and fixes[3]["latitude"] is None
    assert fixes[3]["why"] == "RMC status V (the receiver's warning)"
    assert fixes[3]["position_covariance"][0] is None  # infinite: JSON has no infinity
    assert summary["epochs"]["fixes"] == 3 and summary["sentences"]["refused"] == 0


def test_a_log_without_a_fix_exits_1_and_says_why(tmp_path: Path, capsys) -> None:
    log = _log(tmp_path, *(_epoch(k, quality=0, status="V") for k in range(4)))
    assert cli.main(["gps", str(log)]) == 1
    assert "no fix     4 x fix quality 0 (no fix)" in capsys.readouterr().out


@pytest.mark.parametrize(("argument", "message"), [
    ("missing.log", "missing.log: no such file (give an NMEA log, or the receiver's serial port)"),
    ("/dev/ttyNO_SUCH_GPS", "/dev/ttyNO_SUCH_GPS: serial port does not exist (is the receiver plugged in? look for "
                            "it with: ls /dev/ttyUSB* /dev/ttyACM* /dev/serial*)"),
    ("/dev/ttyUSB0:fast", "expected PORT or PORT:BAUD (e.g. /dev/ttyUSB0:4800), got '/dev/ttyUSB0:fast'"),
    (".", ".: is a folder, not an NMEA log or a serial port"),
], ids=["no_file", "no_port", "bad_baud", "folder"])
def test_bad_input_is_one_line_and_exit_2(argument: str, message: str, tmp_path: Path, capsys,
                                          monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    assert cli.main(["gps", argument]) == 2
    captured = capsys.readouterr()
    assert captured.err == message + "\n" and captured.out == ""
