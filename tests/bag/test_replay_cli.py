"""``replay`` beyond the round trip: two parameter sets side by side, and a GPS receiver's NMEA log."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from robomagellan import app
from robomagellan.cli import main
from robomagellan.sim import SimBackend
from tests.hardware.nmea_stand_in import angle, sentence, utc

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def day(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("bags") / "day"
    app.run(app.RunConfig(behaviour=str(ROOT / "behaviours" / "robomagellan.fsm"), time_limit=10.0,
                          record=str(folder)), backend=SimBackend(camera=False))
    return folder


def test_two_parameter_sets_side_by_side(day: Path, tmp_path: Path, capsys) -> None:
    strict = tmp_path / "strict.yaml"
    strict.write_text("localization: {gps_gate: 1.0}\n")  # a gate no honest fix passes for long
    report = tmp_path / "both.json"
    assert main(["replay", str(day), "--params", str(strict), "--baseline-params", "none", "--quiet",
                 "--report", str(report)]) == 0
    both = json.loads(report.read_text())
    new, old = both["new"]["replay"]["localization"], both["baseline"]["replay"]["localization"]
    assert new["rejected_fixes"] > old["rejected_fixes"] and new["fused_fixes"] < old["fused_fixes"]
    assert both["new"]["parameters"] == {"localization": {"gps_gate": 1.0}} and both["baseline"]["parameters"] == {}
    # the baseline is the recorded run itself: its commands are all the same; the stricter gate's are not
    assert both["baseline"]["replay"]["commands"]["differing"] == 0
    out = capsys.readouterr().out
    table = out[out.index(f"{strict} against none"):]
    row = next(line for line in table.splitlines() if line.strip().startswith("fixes rejected"))
    assert row.split()[-2:] == [str(new["rejected_fixes"]), str(old["rejected_fixes"])]
    assert "track apart" in table and "decisions" in table


def test_baseline_parameters_need_new_ones(day: Path, capsys) -> None:
    assert main(["replay", str(day), "--baseline-params", "none", "--quiet"]) == 2
    assert "give --params too" in capsys.readouterr().err


def _nmea_log(path: Path, epochs: int, outlier_at: int) -> Path:
    """A receiver standing still, one epoch a second (GGA + RMC), one fix 50 m off (multipath gone wild)."""
    lines = []
    for k in range(epochs):
        lat = 37.6596071 + (50.0 / 111_000 if k == outlier_at else 0.0)
        t = utc(43200.0 + k)
        lines.append(sentence(f"GPGGA,{t},{angle(lat, 2, 'NS')},{angle(-121.8862376, 3, 'EW')},1,09,0.9,120.5,M,"
                              "-29.9,M,,"))
        lines.append(sentence(f"GPRMC,{t},A,{angle(lat, 2, 'NS')},{angle(-121.8862376, 3, 'EW')},0.0,0.0,"
                              "240526,,,A"))
        lines.append(b"$GPGSV,3,1,09,01,40,083,46,02,17,308,41,12,07,344,39,14,22,228,45*75\r\n" * 3)
    path.write_bytes(b"".join(lines))
    return path


def test_a_receivers_nmea_log_replays_through_the_gps_module(tmp_path: Path) -> None:
    log = _nmea_log(tmp_path / "receiver.log", epochs=40, outlier_at=25)
    report = tmp_path / "nmea.json"
    assert main(["replay", str(log), "--quiet", "--report", str(report)]) == 0
    rep = json.loads(report.read_text())["replay"]
    assert rep["bag_kind"] == "NMEA log at 9600 baud" and rep["gps"]["fixes"] == 40
    loc = rep["localization"]
    assert loc["gps"] == 40 and loc["origin_fixes"] == 10
    assert loc["rejected_fixes"] == 1 and loc["fused_fixes"] == 29  # the 50 m jump, and only it
    assert abs(loc["final"]["x"]) < 1.0 and abs(loc["final"]["y"]) < 1.0  # still where it stood


def test_an_nmea_log_takes_no_topic_mapping(tmp_path: Path, capsys) -> None:
    log = _nmea_log(tmp_path / "receiver.log", epochs=3, outlier_at=-1)
    mapping = tmp_path / "map.yaml"
    mapping.write_text("topics: {/fix: /gps/fix}\n")
    assert main(["replay", str(log), "--map-topics", str(mapping), "--quiet"]) == 2
    assert "takes no --map-topics" in capsys.readouterr().err
