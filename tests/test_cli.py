"""The command line: exit statuses, one clear line for bad input, graph, library listing."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

from robomagellan.cli import main

ROOT = Path(__file__).resolve().parents[1]
SQUARE_DANCE = ROOT / "behaviours" / "square_dance.fsm"


@pytest.fixture
def board_port():
    """A serial device's name where no board answers: a pseudo-terminal's."""
    master, slave = os.openpty()
    yield os.ttyname(slave)
    os.close(master)
    os.close(slave)


def cli(*args):
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    return subprocess.run([sys.executable, "-m", "robomagellan", *args], capture_output=True, text=True,
                          env=env, cwd=ROOT, timeout=120)


def test_help_everywhere():
    for args in ([], ["check"], ["graph"], ["library"], ["run"]):
        done = cli(*args, "--help")
        assert done.returncode == 0 and "usage:" in done.stdout, args


def test_no_command_lists_the_commands_and_exits_2():
    done = cli()
    assert done.returncode == 2
    for command in ("check", "graph", "library", "run", "plan", "inspect", "sweep"):
        assert f"\n    {command} " in done.stderr, command
    assert "error:" not in done.stderr and done.stdout == ""


def test_run_prints_a_summary_and_exits_0():
    done = cli("run", str(SQUARE_DANCE), "--time-limit", "30")
    assert done.returncode == 0, done.stderr
    assert "final state    desligar" in done.stdout
    assert "result         stopped" in done.stdout  # no cone to touch in the thesis example
    assert "Traceback" not in done.stderr


@pytest.mark.parametrize("args, message", [
    (["run", "missing.fsm"], "missing.fsm:1:1: error: behaviour file not found"),
    (["check", "missing.fsm"], "missing.fsm:1:1: error: behaviour file not found"),
    (["run", "behaviours/square_dance.fsm", "--report", "/no/such/folder/r.json"],
     "--report /no/such/folder/r.json: folder /no/such/folder does not exist"),
    (["run", "behaviours/square_dance.fsm", "--plugin", "nothere.py"], "nothere.py: no such plugin file"),
    (["check", "behaviours"], "behaviours:1:1: error: is a directory, not a behaviour file"),
    (["run", "behaviours/square_dance.fsm", "--params", "tuning.yaml"], "tuning.yaml: parameter file not found"),
])
def test_bad_input_is_one_clear_message_and_exit_2(args, message):
    done = cli(*args)
    assert done.returncode == 2
    assert message in done.stdout + done.stderr
    assert "Traceback" not in done.stderr


def test_bad_option_value_is_an_argparse_error():
    done = cli("run", str(SQUARE_DANCE), "--rate", "-3")
    assert done.returncode == 2 and "must be a positive number" in done.stderr


def test_graph_dot_and_mermaid_label_transitions_and_mark_the_initial_state(capsys):
    assert main(["graph", str(SQUARE_DANCE)]) == 0
    dot = capsys.readouterr().out
    assert '__start -> "configuracoes_iniciais";' in dot
    assert '"andar_5_metros_para_frente" -> "virar_para_direita" [label="odometria_x_maior(value: 5) (line 25)"];' in dot
    assert main(["graph", str(SQUARE_DANCE), "--format", "mermaid"]) == 0
    mermaid = capsys.readouterr().out
    assert mermaid.startswith("stateDiagram-v2\n")
    assert "[*] --> s0" in mermaid and "s3 --> s4 : danca_completa() (line 31)" in mermaid


def test_graph_of_an_invalid_file_prints_diagnostics_and_exits_2(tmp_path, capsys):
    bad = tmp_path / "bad.fsm"
    bad.write_text(SQUARE_DANCE.read_text().replace("next: desligar", "next: deslig"))
    assert main(["graph", str(bad)]) == 2
    assert "'deslig' is not a declared state; did you mean 'desligar'?" in capsys.readouterr().err


def test_library_lists_every_spec_name_and_docs_are_current(capsys):
    from robomagellan.app import build_library, run_modules
    from robomagellan.organizational.listing import to_markdown

    assert main(["library"]) == 0
    text = capsys.readouterr().out
    library = build_library()
    for spec in library.actions() + library.conditions():
        assert spec.signature() in text
    # the 17 actions and 12 conditions of SPEC 4 are all there, under those names
    spec4_actions = ["change_state", "print", "add_timer", "reset_timer", "add_counter", "reset_counter",
                     "increment_counter", "set_map_path_goal_gps", "publish_map_bottom_left_corner",
                     "request_route_calculation", "insert_us_obstacles_in_map", "set_calculating_route",
                     "send_enable_path_follow", "insert_camera_readings_in_map", "set_velocity",
                     "send_enable_follow_camera", "request_set_origin"]
    spec4_conditions = ["check_timer", "check_counter_bigger", "check_counter_smaller", "us_reading_smaller",
                        "check_touch_sensor", "check_green_button", "check_black_button", "odom_ok",
                        "distant_from_route", "check_origin_received", "route_calculated", "cone_found"]
    assert len(spec4_actions) == 17 and len(spec4_conditions) == 12
    for name in spec4_actions:
        assert library.get(name).kind == "action", name
    for name in spec4_conditions:
        assert library.get(name).kind == "condition", name
    # and every module's parameters, as --params sets them
    for module in run_modules():
        assert f"\n  {module.name}: {module.description}\n" in text
        for p in module.PARAMETERS:
            assert f"\n      {p.name}: " in text, (module.name, p.name)
    doc = (ROOT / "docs" / "library.md").read_text(encoding="utf-8")
    assert doc == to_markdown(library, run_modules()), \
        "docs/library.md is stale: python -m robomagellan library --format markdown > docs/library.md"


BAD_PLUGIN = "import math\n\nVALUE = math.sqrt(-1)\n"
BAD_BEHAVIOUR = SQUARE_DANCE.read_text().replace("next: desligar", "next: deslig")


@pytest.mark.parametrize("case, message", [
    ("unknown site", "course 'nosite/default': is not a known course"),
    ("behaviour with errors", "'deslig' is not a declared state; did you mean 'desligar'?"),
    ("plugin that fails to import", ":3: cannot load plugin: ValueError: math domain error"),
    ("report on a read-only file system", "--report /proc/robomagellan-report.json: not writable"),
])
def test_bad_run_input_is_refused_before_the_run_starts_with_exit_2(tmp_path, case, message):
    behaviour, extra = str(SQUARE_DANCE), []
    if case == "unknown site":
        extra = ["--course", "nosite/default"]
    elif case == "behaviour with errors":
        behaviour = str(tmp_path / "bad.fsm")
        (tmp_path / "bad.fsm").write_text(BAD_BEHAVIOUR)
    elif case == "plugin that fails to import":
        (tmp_path / "bad.py").write_text(BAD_PLUGIN)
        extra = ["--plugin", str(tmp_path / "bad.py")]
    else:
        extra = ["--report", "/proc/robomagellan-report.json"]
    done = cli("run", behaviour, *extra)
    assert done.returncode == 2, done.stderr
    assert message in done.stderr and "Traceback" not in done.stderr
    assert done.stdout == ""  # no summary: nothing ran
    if case != "behaviour with errors":  # (a behaviour's diagnostics show the line and a caret)
        assert len(done.stderr.strip().splitlines()) == 1


def test_gps_without_hardware_is_one_clear_line_and_exit_2(capsys):
    assert main(["run", str(SQUARE_DANCE), "--gps", "/dev/ttyUSB0"]) == 2
    out, err = capsys.readouterr()
    assert out == ""  # nothing ran
    assert err == ("--gps reads the robot's GPS receiver: give --hardware PORT too (the simulator has its own "
                   "GPS)\n")


@pytest.mark.parametrize("value, expected", [
    ("/dev/ttyUSB0", ("/dev/ttyUSB0", None)), ("/dev/ttyUSB0:4800", ("/dev/ttyUSB0", 4800)),
    ("socket://localhost:7000", ("socket://localhost:7000", None))])
def test_the_gps_option_takes_a_port_and_an_optional_baud_rate(board_port, tmp_path, value, expected):
    from robomagellan.cli import _backend, build_parser

    board = board_port  # --hardware checks that the port is a serial device: a pty is one
    args = build_parser().parse_args(["run", str(SQUARE_DANCE), "--hardware", str(board), "--gps", value])
    assert args.gps == expected
    port, baud = expected
    assert _backend(args).gps == ({"port": port} if baud is None else {"port": port, "baudrate": baud})


@pytest.mark.parametrize("value", ["/dev/ttyUSB0:fast", "/dev/ttyUSB0:12", ":4800"])
def test_a_bad_gps_baud_rate_is_an_argparse_error(capsys, value):
    with pytest.raises(SystemExit) as exit_:
        main(["run", str(SQUARE_DANCE), "--hardware", "/dev/ttyACM0", "--gps", value])
    assert exit_.value.code == 2
    assert f"argument --gps: expected PORT or PORT:BAUD (e.g. /dev/ttyUSB0:4800), got '{value}'" in \
        capsys.readouterr().err


def test_imu_without_hardware_is_one_clear_line_and_exit_2(capsys):
    assert main(["run", str(SQUARE_DANCE), "--imu", "/dev/serial0"]) == 2
    out, err = capsys.readouterr()
    assert out == ""  # nothing ran
    assert err == "--imu reads the robot's BNO055 IMU: give --hardware PORT too (the simulator has its own IMU)\n"


@pytest.mark.parametrize("value, expected", [
    ("/dev/serial0", {"port": "/dev/serial0"}), ("/dev/ttyAMA0:57600", {"port": "/dev/ttyAMA0", "baudrate": 57600}),
    ("socket://localhost:7001", {"port": "socket://localhost:7001"})])
def test_the_imu_option_takes_a_port_and_an_optional_baud_rate(board_port, tmp_path, value, expected):
    from robomagellan.cli import _backend, build_parser

    board = board_port
    args = build_parser().parse_args(["run", str(SQUARE_DANCE), "--hardware", str(board), "--imu", value,
                                      "--gps", "/dev/ttyUSB0:4800"])
    backend = _backend(args)
    assert {key: backend.imu[key] for key in ("port", "baudrate") if key in backend.imu} == expected
    assert backend.gps == {"port": "/dev/ttyUSB0", "baudrate": 4800}  # each its own


def test_the_imu_takes_its_mounting_from_the_robot_profile_and_the_declination_from_the_sites_map(board_port, tmp_path):
    from robomagellan.cli import _backend, build_parser

    bruce = (Path(__file__).parents[1] / "robomagellan" / "data" / "robots" / "bruce.yaml").read_text()
    turned = bruce
    for line, instead in (("imu:\n  rate: 50\n", "imu:\n  rate: 40\n"), ("  yaw_offset: 0 ", "  yaw_offset: 90 "),
                          ("  upside_down: false ", "  upside_down: true ")):
        assert turned.count(line) == 1, line
        turned = turned.replace(line, instead)
    profile = tmp_path / "bruce_turned.yaml"
    profile.write_text(turned)
    args = build_parser().parse_args(["run", str(SQUARE_DANCE), "--hardware", board_port,
                                      "--imu", "/dev/serial0", "--robot", str(profile),
                                      "--course", "brasilia_block/odometry_route"])
    imu = _backend(args).imu
    # maps/brasilia_block/map.yaml: geo.magnetic_declination -22.4 (west); bruce's 1 degree and 0.01 rad/s
    assert imu == {"port": "/dev/serial0", "rate": 40.0, "yaw_offset": 90.0, "upside_down": True,
                   "yaw_noise": pytest.approx(1.0), "yaw_rate_noise": 0.01, "declination": -22.4}


def test_a_site_without_a_declination_is_one_warning_and_the_compass_taken_as_true_north(capsys):
    from types import SimpleNamespace

    from robomagellan.cli import _imu_params
    from robomagellan.robot import load_robot

    site = SimpleNamespace(costmap=SimpleNamespace(geo=None), map_path=Path("/sites/somewhere/map.yaml"))
    params = _imu_params(("/dev/serial0", None), load_robot("bruce"), site)
    assert "declination" not in params  # the module's default: 0
    assert capsys.readouterr().err == (
        "warning: /sites/somewhere/map.yaml gives no geo.magnetic_declination: the IMU's compass heading is taken "
        "as true north, off by the site's declination (NOAA's calculator gives it for a place and year)\n")


def test_a_bad_imu_baud_rate_is_an_argparse_error(capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["run", str(SQUARE_DANCE), "--hardware", "/dev/ttyACM0", "--imu", "/dev/serial0:fast"])
    assert exit_.value.code == 2
    assert "argument --imu: expected PORT or PORT:BAUD (e.g. /dev/serial0:115200), got '/dev/serial0:fast'" in \
        capsys.readouterr().err


def test_camera_without_hardware_is_one_clear_line_and_exit_2(capsys):
    assert main(["run", str(SQUARE_DANCE), "--camera", "/dev/video0"]) == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert err == "--camera reads the robot's camera: give --hardware PORT too (the simulator renders its own)\n"


def test_the_camera_option_adds_the_camera_with_the_robots_camera_and_the_robots_profile(board_port, tmp_path):
    import math

    from robomagellan.cli import _backend, build_parser
    from robomagellan.robot import load_robot

    board = board_port
    args = build_parser().parse_args(["run", str(SQUARE_DANCE), "--hardware", str(board), "--camera", "0",
                                      "--robot", "pioneer3at"])
    backend = _backend(args)
    spec = load_robot("pioneer3at").camera
    assert backend.camera_params == {"device": "0", "width": spec.width, "height": spec.height_px,
                                     "rate": spec.rate, "hfov": math.degrees(spec.hfov)}
    assert backend.camera and backend.robot == load_robot("pioneer3at")
    without = _backend(build_parser().parse_args(["run", str(SQUARE_DANCE), "--hardware", str(board)]))
    assert not without.camera and without.camera_params is None and without.gps is None and without.imu is None
