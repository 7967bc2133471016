"""Fixtures of the simulator tests (helpers live in simkit.py)."""

from pathlib import Path

import pytest
from .simkit import OPEN_FIELD, write_course


@pytest.fixture
def open_field(tmp_path) -> Path:
    """A 40 x 20 m empty field; the robot starts at (5, 10) facing east."""
    return write_course(tmp_path / "field", OPEN_FIELD)
