"""A simulated run recorded, read back by three readers, and replayed: the same outputs and decisions.

One run of the RoboMagellan behaviour on the fine-approach course (camera on,
8 s: the origin is set, a route planned, the camera sees the cone) is recorded once
for the whole module; what was published is captured beside the bag, as the
reference the bag is checked against.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader

from robomagellan import app
from robomagellan.bag import convert
from robomagellan.bag.reader import open_bag, readings
from robomagellan.cli import main
from robomagellan.sim import SimBackend

ROOT = Path(__file__).resolve().parents[2]
BEHAVIOUR = ROOT / "behaviours" / "robomagellan.fsm"
SECONDS = 8.0


@pytest.fixture(scope="module")
def recorded(tmp_path_factory: pytest.TempPathFactory):
    folder = tmp_path_factory.mktemp("bags") / "day1"
    published: dict[str, list] = {}

    def capture(rt, _controller) -> None:
        for name in rt.bus.topics():
            kind = rt.bus.topic_type(name)
            rt.bus.listen(name, kind, lambda m, n=name: published.setdefault(n, []).append((rt.clock.now(), m)),
                          passive=True)

    outcome = app.run(app.RunConfig(behaviour=str(BEHAVIOUR), time_limit=SECONDS, record=str(folder)),
                      backend=SimBackend("competition_field/fine_approach"), on_start=capture)
    return folder, published, outcome


def test_the_bag_holds_every_message_exactly_as_published(recorded) -> None:
    folder, published, outcome = recorded
    assert outcome.as_dict()["recording"]["path"] == str(folder)
    back: dict[str, list] = {}
    for r in readings(open_bag(folder)):
        back.setdefault(r.topic, []).append((r.time, r.message))
    checked = 0
    for topic, messages in published.items():
        if topic not in back:
            continue
        # the capture starts once the loop runs: the messages of time 0 came before it
        want = [(t, m) for t, m in messages if t > 0]
        got = [(t, m) for t, m in back[topic] if t > 0]
        assert len(got) == len(want), topic
        for (t1, m1), (t2, m2) in zip(got, want):
            assert t1 == t2 and (m1 == m2 or repr(m1) == repr(m2)), (topic, t1, m1, m2)
        checked += len(want)
    assert {"/odom", "/imu", "/gps/fix", "/sonar/us6", "/camera/image", "/cmd_vel", "/odom/filtered", "/route",
            "/fsm/transition", "/rf", "/buttons", "/bumper", "/link"} <= set(back)
    assert checked > 3000


def test_rosbags_and_the_mcap_library_read_it(recorded) -> None:
    folder, published, _ = recorded
    ts = convert.typestore()
    with AnyReader([folder], default_typestore=ts) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        counts = {c.topic: c.msgcount for c in reader.connections}
        first_imu = next(reader.deserialize(raw, c.msgtype) for c, _, raw in reader.messages()
                         if c.topic == "/imu")
    assert types["/odom"] == "nav_msgs/msg/Odometry" and types["/imu"] == "sensor_msgs/msg/Imu"
    assert types["/gps/fix"] == "sensor_msgs/msg/NavSatFix" and types["/sonar/us1"] == "sensor_msgs/msg/Range"
    assert types["/camera/image"] == "sensor_msgs/msg/Image" and types["/cmd_vel"] == "geometry_msgs/msg/Twist"
    assert types["/bumper"] == "std_msgs/msg/Bool" and types["/diagnostics"] == "diagnostic_msgs/msg/DiagnosticArray"
    assert counts["/imu"] >= len([m for t, m in published["/imu"]]) > 0
    assert first_imu.angular_velocity_covariance[8] >= 0.0

    mcap_file = folder / f"{folder.name}.mcap"
    with open(mcap_file, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        channels = {c.topic: c for c in summary.channels.values()}
        schemas = summary.schemas
        assert reader.get_header().profile == "ros2"
        assert all(c.message_encoding == "cdr" for c in channels.values())
        assert schemas[channels["/odom"].schema_id].name == "nav_msgs/msg/Odometry"
        assert schemas[channels["/odom"].schema_id].encoding == "ros2msg"
        assert any(m.name == "rosbag2" for m in reader.iter_metadata())
        odom = [(msg.log_time, msg.data) for _, ch, msg in reader.iter_messages(topics=["/odom"])]
    # the mcap library's bytes are the same messages the robot published (decoded with the bag's types)
    mine = [m for t, m in published["/odom"] if t > 0]
    theirs = [ts.deserialize_cdr(data, "nav_msgs/msg/Odometry") for ns, data in odom if ns > 0]
    assert len(theirs) == len(mine)
    assert all(abs(a.pose.pose.position.x - b.pose.x) == 0.0 for a, b in zip(theirs, mine))


def test_the_metadata_says_what_the_run_was(recorded) -> None:
    folder, _, outcome = recorded
    info = yaml.safe_load((folder / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["storage_identifier"] == "mcap"
    custom = info["custom_data"]
    assert custom["behaviour_text"] == BEHAVIOUR.read_text(encoding="utf-8")
    assert custom["robot_name"] == "bruce" and json.loads(custom["robot"])["name"] == "bruce"
    assert custom["course"] and Path(custom["course_file"]).read_text(encoding="utf-8") == custom["course_text"]
    assert custom["seed"] == "0" and custom["backend"] == "sim"
    assert json.loads(custom["course_variables"])["final.latitude"] == outcome.as_dict()["ground_truth"].get(
        "final_latitude", json.loads(custom["course_variables"])["final.latitude"])


def test_a_replay_gives_the_same_outputs_and_decisions_tick_for_tick(recorded, tmp_path: Path, capsys) -> None:
    folder, published, outcome = recorded
    report = tmp_path / "replay.json"
    assert main(["replay", str(folder), "--quiet", "--report", str(report)]) == 0
    replayed = json.loads(report.read_text())
    rep = replayed["replay"]
    # the trace, as recorded and as replayed (the same tick after tick):
    #   0.00 esperar_botao -> ... the transitions of the original run, at the same instants
    assert replayed["transitions"] == outcome.as_dict()["transitions"] and len(outcome.as_dict()["transitions"]) >= 4
    assert rep["decisions"]["same"]
    # every /cmd_vel the arbiter published, at every tick (and again when a request came)
    assert rep["commands"]["compared"] == rep["commands"]["recorded"] >= len(published["/cmd_vel"]) > 150
    assert rep["commands"]["differing"] == 0
    # every estimate of the localization, to the bit
    assert rep["track"]["compared"] == rep["track"]["identical"] >= 20 * (SECONDS - 1)
    assert replayed["routes"] == outcome.as_dict()["routes"] >= 1
    assert rep["replayed"]["/camera/image"] > 50
    # the cone detector saw, frame for frame, what it saw in the run
    assert rep["vision"]["detections"] == sum(m.found for _, m in published["/cone"]) > 10
    out = capsys.readouterr().out
    assert "all the same" in out and "the same" in out and "recorded by this robot" in out


def test_a_bag_cut_short_replays_up_to_where_it_breaks(recorded, tmp_path: Path, capsys) -> None:
    folder, _, _ = recorded
    cut = tmp_path / "cut"
    cut.mkdir()
    data = (folder / f"{folder.name}.mcap").read_bytes()
    (cut / "cut.mcap").write_bytes(data[:len(data) * 6 // 10])  # the power went: no index, no metadata.yaml
    report = tmp_path / "cut.json"
    assert main(["replay", str(cut), "--quiet", "--report", str(report)]) == 0
    rep = json.loads(report.read_text())["replay"]
    assert "cut short" in rep["broken"]
    assert 1.0 < rep["replayed_until_s"] < SECONDS - 1.0
    assert rep["commands"]["differing"] == 0 and rep["commands"]["compared"] > 20  # what there was, the same
    assert rep["own_bag"]  # its description came from the /robomagellan/run topic, written first
    assert "cut short" in capsys.readouterr().out


@pytest.mark.parametrize("damage, expected", [
    ("empty", "is empty"),
    ("missing", "no such bag"),
    ("not a bag", "not a bag"),
])
def test_a_bag_that_cannot_be_read_is_one_line(tmp_path: Path, capsys, damage: str, expected: str) -> None:
    path = tmp_path / "x.mcap"
    if damage == "empty":
        path.write_bytes(b"")
    elif damage == "not a bag":
        path = tmp_path / "notes.txt"
        path.write_text("hello")
    assert main(["replay", str(path), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert expected in err and len(err.splitlines()) == 1 and "Traceback" not in err


def test_recording_into_a_folder_that_exists_is_refused_before_the_run(recorded, capsys) -> None:
    folder, _, _ = recorded
    assert main(["run", str(BEHAVIOUR), "--backend", "kinematic", "--quiet", "--record", str(folder)]) == 2
    err = capsys.readouterr().err
    assert "already exists" in err and len(err.strip().splitlines()) == 1


def test_the_bag_can_be_copied_and_replayed_elsewhere(recorded, tmp_path: Path) -> None:
    folder, _, _ = recorded
    moved = tmp_path / "moved"
    shutil.copytree(folder, moved)
    bag = open_bag(moved)
    assert bag.own and bag.kind == "ROS 2 (mcap)" and bag.broken is None
