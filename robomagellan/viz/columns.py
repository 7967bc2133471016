"""Samples buffered per entity and sent to rerun as columns: one call per entity per batch, one row per time.

A run samples poses at 10 Hz and hears commands at 20 Hz or more; one
``rr.log`` per sample would cost more than the run itself. Each buffer
keeps its entity's rows and sends them with one ``rr.send_columns``. A
time holds one row: a sample at the time of the buffer's last one replaces
it (the last command at an instant is the one the wheels got).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import rerun as rr

from .geometry import yaw_quaternions
from .recording import Timeline


class _Buffer:
    """Rows of one entity, keyed by time: a row at the last row's time replaces it."""

    def __init__(self, entity: str) -> None:
        self.entity = entity
        self.times: list[float] = []
        self.rows: list[Any] = []

    def _add(self, stamp: float, row: Any) -> None:
        if self.times and stamp == self.times[-1]:
            self.rows[-1] = row
        else:
            self.times.append(stamp)
            self.rows.append(row)

    def send(self, rec: Any, timeline: Timeline) -> int:
        """Send the buffered rows; returns how many."""
        count = len(self.times)
        if count:
            rr.send_columns(self.entity, indexes=[timeline.column(self.times)], columns=self._columns(),
                            recording=rec)
            self.times, self.rows = [], []
        return count

    def _columns(self) -> list:
        raise NotImplementedError


class Poses(_Buffer):
    """A frame's pose on the plane over time: ``Transform3D`` rows (translation and yaw)."""

    def add(self, stamp: float, x: float, y: float, theta: float) -> None:
        self._add(stamp, (x, y, theta))

    def _columns(self) -> list:
        poses = np.array(self.rows, float)
        translation = np.column_stack([poses[:, 0], poses[:, 1], np.zeros(len(poses))])
        return list(rr.Transform3D.columns(translation=translation, quaternion=yaw_quaternions(poses[:, 2])))


def _lift(points: np.ndarray, z: float) -> np.ndarray:
    """(N, 2) plane points -> (N, 3) at height ``z`` (drawing order on a top-down view)."""
    points = np.asarray(points, float)
    return np.column_stack([points, np.full(len(points), z)])


class Strips(_Buffer):
    """Line strips on the plane, one row per time, with optional colours (one per strip) and points.

    A row's strips of one length go to rerun as one array (its fast path).
    """

    def __init__(self, entity: str, z: float = 0.0) -> None:
        super().__init__(entity)
        self.z = z

    def add(self, stamp: float, strips: list[np.ndarray], colours: list[int] | None = None,
            points: np.ndarray | None = None) -> None:
        self._add(stamp, (strips, colours, points))

    def _columns(self) -> list:
        flat = [_lift(strip, self.z) for strips, _, _ in self.rows for strip in strips]
        fields: dict[str, Any] = {"strips": np.stack(flat) if len({len(s) for s in flat}) == 1 else flat}
        if any(c is not None for _, c, _ in self.rows):
            fields["colors"] = np.array([c for _, row, _ in self.rows for c in (row or ())], np.uint32)
        columns = list(rr.LineStrips3D.columns(**fields).partition([len(strips) for strips, _, _ in self.rows]))
        if any(p is not None for _, _, p in self.rows):
            points = [np.zeros((0, 2)) if p is None else np.asarray(p, float).reshape(-1, 2) for _, _, p in self.rows]
            columns += rr.Points3D.columns(positions=_lift(np.concatenate(points), self.z)).partition(
                [len(p) for p in points])
        return columns


class Points(_Buffer):
    """One point on the plane per row (a GPS fix): the blueprint shows the rows up to the cursor."""

    def __init__(self, entity: str, z: float = 0.0) -> None:
        super().__init__(entity)
        self.z = z

    def add(self, stamp: float, x: float, y: float) -> None:
        self._add(stamp, (x, y))

    def _columns(self) -> list:
        return list(rr.Points3D.columns(positions=_lift(np.array(self.rows, float), self.z)))


class Series(_Buffer):
    """Samples of one or more scalars (one plot line each)."""

    def add(self, stamp: float, *values: float) -> None:
        self._add(stamp, values)

    def _columns(self) -> list:
        values = np.array(self.rows, float)
        return list(rr.Scalars.columns(scalars=values.ravel()).partition([values.shape[1]] * len(values)))
