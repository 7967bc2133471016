"""Every executive level the product ships offers the whole Backend protocol: the run reads it without probing."""

import inspect

import pytest

from robomagellan.bag.nmea_replay import NmeaReplayBackend
from robomagellan.bag.replay import ReplayBackend
from robomagellan.executive.backend import Backend, SiteMap
from robomagellan.executive.kinematic import KinematicBackend
from robomagellan.hardware.backend import HardwareBackend
from robomagellan.sim.backend import SimBackend

#: what the protocol declares: its attributes and its methods
ATTRIBUTES = tuple(Backend.__annotations__)
METHODS = tuple(name for name, value in vars(Backend).items() if inspect.isfunction(value) and not name.startswith("_"))


def test_the_protocol_declares_what_the_run_reads():
    assert {"simulated", "robot", "camera", "course_name", "course_file"} <= set(ATTRIBUTES)
    assert {"install", "course_variables", "site", "ground_truth", "summary"} <= set(METHODS)


def _backends(tmp_path):
    log = tmp_path / "gps.nmea"
    log.write_bytes(b"")
    return {
        "sim": SimBackend("competition_field/default"),
        "kinematic": KinematicBackend(),
        "hardware": HardwareBackend("/dev/null"),
        "nmea replay": NmeaReplayBackend(log),
    }


@pytest.mark.parametrize("which", ["sim", "kinematic", "hardware", "nmea replay"])
def test_a_backend_has_every_member_of_the_protocol(tmp_path, which):
    backend = _backends(tmp_path)[which]
    missing = [name for name in ATTRIBUTES + METHODS if not hasattr(backend, name)]
    assert missing == [], f"{which} lacks {missing}"
    assert isinstance(backend.simulated, bool) and isinstance(backend.camera, bool)
    assert isinstance(backend.site(), SiteMap)


def test_the_simulator_names_its_course_and_its_file():
    sim = SimBackend("competition_field/default")
    assert sim.course_name == "competition_field/default"
    assert sim.course_file is not None and sim.course_file.name == "world.yaml"
    assert sim.ground_truth() is sim.truth


def test_a_bag_replay_declares_every_member_on_its_class():
    # a ReplayBackend needs a bag to be made: its class carries (or computes) every member
    missing = [name for name in ATTRIBUTES + METHODS if not hasattr(ReplayBackend, name)]
    assert missing == []
