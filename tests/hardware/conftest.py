"""Shared fixtures: the firmware, host tests and emulator are built once per run."""

from __future__ import annotations

import os
from collections.abc import Iterator

import pytest

from robomagellan.hardware.emulator import BoardEmulator, build_firmware, first_on_the_cpu

from .pi_stand_in import PiStandIn


@pytest.fixture(scope="session")
def firmware_built() -> None:
    """``make -C firmware`` (both ELFs, the host tests, the simavr harness)."""
    build_firmware("all")


@pytest.fixture
def sensor_board(firmware_built: None) -> Iterator[BoardEmulator]:
    """The emulated sensor board alone, paced to the wall clock."""
    with BoardEmulator(sensor=True, realtime=True) as emulator:
        yield emulator


@pytest.fixture
def pi(sensor_board: BoardEmulator) -> Iterator[PiStandIn]:
    stand_in = PiStandIn(sensor_board.port)
    yield stand_in
    stand_in.close()


@pytest.fixture
def pi_first_on_the_cpu() -> Iterator[None]:
    """The test's own thread - the Pi's software, when a test runs a device module in-process on the wall
    clock - first on the CPU for the test, as the emulated boards, the stand-in devices and a bench run's Pi
    process are (``first_on_the_cpu``): on the robot the Pi runs nothing else, so a loaded host must starve
    other processes, not the one whose timing the test judges. Its priority is given back after."""
    before = os.getpriority(os.PRIO_PROCESS, 0)  # Linux: this thread's
    first_on_the_cpu()
    yield
    try:
        os.setpriority(os.PRIO_PROCESS, 0, before)
    except OSError:
        pass
