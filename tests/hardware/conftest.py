"""Shared fixtures: the firmware, host tests and emulator are built once per run."""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from robomagellan.hardware.emulator import BoardEmulator, build_firmware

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
