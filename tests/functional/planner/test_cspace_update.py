"""Temporary obstacles: the windowed update of a C-space is bit for bit a fresh build with the extra cells."""

import math
from pathlib import Path

import numpy as np
import pytest

from .plannertools import cspace_of, grid_map, wall_with_gap

from robomagellan.functional.planner import cspace as cspace_module
from robomagellan.functional.planner.cspace import ConfigurationSpace, InflationSettings
from robomagellan.functional.planner.obstacles import disc_cells
from robomagellan.geo.costmap import load_map

FIELD = Path(__file__).resolve().parents[3] / "maps" / "competition_field" / "map.yaml"


def fresh_with(cs: ConfigurationSpace, extra: np.ndarray) -> ConfigurationSpace:
    """What ``cs.with_obstacles(extra)`` must equal: a C-space built from scratch with every extra cell."""
    cost = cs.costmap.cost
    base = cost >= cs.settings.lethal_cost
    if not cs.settings.unknown_is_free:
        base |= cost == -1
    return ConfigurationSpace(cs.costmap, cs.settings, extra_obstacles=(cs.obstacle & ~base) | extra)


def assert_identical(updated: ConfigurationSpace, fresh: ConfigurationSpace) -> None:
    for name in ("obstacle", "blocked", "free", "component", "region_sizes"):
        a, b = getattr(updated, name), getattr(fresh, name)
        assert a.dtype == b.dtype and a.shape == b.shape, name
        assert np.array_equal(a, b), f"{name}: {int((a != b).sum())} cells differ"
    assert updated.component_count == fresh.component_count
    assert (updated.penalty is None) == (fresh.penalty is None)
    if fresh.penalty is not None:
        assert np.array_equal(updated.penalty, fresh.penalty)
    assert updated._safe.tobytes() == fresh._safe.tobytes(), "tracing table differs"
    assert updated._safe.typecode == fresh._safe.typecode


def check(cs: ConfigurationSpace, extra: np.ndarray, labels: "LabelCount | None" = None) -> ConfigurationSpace:
    updated = cs.with_obstacles(extra)
    if labels is not None:
        labels.in_update = labels.calls  # before the fresh build labels its map too
    assert_identical(updated, fresh_with(cs, extra))
    return updated


class LabelCount:
    """Counts whole-map labellings (the general path of the regions' update)."""

    def __init__(self, monkeypatch):
        self.calls = 0
        #: the labellings that the update made (set by :func:`check`)
        self.in_update = -1
        whole = ConfigurationSpace._label_regions

        def counted(cs):
            self.calls += 1
            whole(cs)

        monkeypatch.setattr(ConfigurationSpace, "_label_regions", counted)


def test_distances_are_the_float32_roots_of_the_exact_squared_distances():
    # Small grids take OpenCV's IPP path (a few ulps off) and large ones its own exact one: both must
    # give the same exact values, or a window would not match the whole map.
    rng = np.random.default_rng(7)
    for shape in [(40, 60), (100, 100), (300, 37), (150, 130)]:
        mask = rng.random(shape) < 0.002
        mask[rng.integers(shape[0]), rng.integers(shape[1])] = True
        jj, ii = np.mgrid[:shape[0], :shape[1]]
        squared = np.full(shape, np.iinfo(np.int64).max)
        for j, i in np.argwhere(mask):
            np.minimum(squared, (jj - j) ** 2 + (ii - i) ** 2, out=squared)
        expected = np.sqrt(squared.astype(np.float32))
        assert np.array_equal(cspace_module._distance_to(mask), expected), shape


@pytest.fixture(scope="module")
def field() -> ConfigurationSpace:
    return ConfigurationSpace(load_map(FIELD), InflationSettings())


def discs(cs: ConfigurationSpace, centres, radius: float = 1.0) -> np.ndarray:
    return disc_cells(cs.costmap, np.asarray(centres, float).reshape(-1, 2), radius)


def arc_around(cs: ConfigurationSpace, cell, distance: float = 2.0, spread: float = 1.0) -> np.ndarray:
    """Sonar-like discs on an arc ``distance`` m from the centre of ``cell`` (column, row)."""
    x, y = cs.to_map(cell[0] + 0.5, cell[1] + 0.5)
    angles = np.linspace(-spread, spread, 9)
    return discs(cs, np.column_stack([x + distance * np.cos(angles), y + distance * np.sin(angles)]))


def test_an_obstacle_in_the_open_field_is_the_fresh_build_without_relabelling(field, monkeypatch):
    safe = np.frombuffer(field._safe, np.float32).reshape(field.height + 2, field.width + 2)[1:-1, 1:-1]
    j, i = np.unravel_index(int(np.argmax(safe)), safe.shape)  # the most open cell: the widest window
    labels = LabelCount(monkeypatch)
    updated = check(field, arc_around(field, (i, j)), labels)
    assert labels.in_update == 0  # the windowed path, not the general one
    assert updated.blocked.sum() > field.blocked.sum()


def test_obstacles_beside_mapped_obstacles_are_the_fresh_build(field):
    rng = np.random.default_rng(3)
    edge = field.free & ~np.roll(field.free, 1, axis=1)  # free cells with a blocked cell to their left
    edge[:, 0] = False
    cells = np.argwhere(edge)
    for j, i in cells[rng.choice(len(cells), 4, replace=False)]:
        check(field, arc_around(field, (i, j), distance=1.0, spread=2.5))


def test_obstacles_at_the_map_edge_and_corner_are_the_fresh_build(field):
    w, h = field.width * field.resolution, field.height * field.resolution
    check(field, discs(field, [[0.1, 0.1], [1.0, 0.3]]))
    check(field, discs(field, [[w - 0.3, h / 2], [w - 0.3, h / 2 + 1.5], [w + 0.5, h / 2 + 3.0]]))
    check(field, discs(field, [[w / 3, h - 0.1]], radius=2.0))


def test_a_ring_of_obstacles_that_cuts_off_a_pocket_is_the_fresh_build(field, monkeypatch):
    safe = np.frombuffer(field._safe, np.float32).reshape(field.height + 2, field.width + 2)[1:-1, 1:-1]
    j, i = np.unravel_index(int(np.argmax(safe)), safe.shape)
    x, y = field.to_map(i + 0.5, j + 0.5)
    angles = np.linspace(0.0, 2 * math.pi, 24, endpoint=False)
    ring = discs(field, np.column_stack([x + 3.0 * np.cos(angles), y + 3.0 * np.sin(angles)]))
    labels = LabelCount(monkeypatch)
    updated = check(field, ring, labels)
    assert updated.component_count == field.component_count + 1  # the pocket inside the ring
    assert labels.in_update == 1


def test_temporary_obstacles_add_up_over_several_updates(field):
    safe = np.frombuffer(field._safe, np.float32).reshape(field.height + 2, field.width + 2)[1:-1, 1:-1]
    j, i = np.unravel_index(int(np.argmax(safe)), safe.shape)
    once = check(field, arc_around(field, (i, j)))
    twice = check(once, arc_around(field, (i + 10, j + 5), spread=2.0))
    assert twice.blocked.sum() > once.blocked.sum()


def test_closing_a_gap_splits_the_map_and_renumbers_its_regions_like_a_fresh_build():
    cs = cspace_of(wall_with_gap(size=120, gap_at=90, gap=10), resolution=0.2, robot_radius=0.2)
    assert cs.component_count == 1
    extra = np.zeros(cs.obstacle.shape, bool)
    extra[88:102, 58:62] = True  # plugs the gap
    updated = check(cs, extra)
    assert updated.component_count == 2
    pocket = np.zeros(cs.obstacle.shape, bool)
    pocket[20:30, 20] = pocket[20:30, 30] = pocket[20, 20:31] = pocket[29, 20:31] = True  # a closed box
    assert check(updated, pocket).component_count == 3


def test_intermediate_costs_keep_their_penalty_or_lose_it_like_a_fresh_build():
    cost = np.zeros((80, 90), np.int8)
    cost[30:40, 40:60] = 50
    cost[5:8, 5:8] = 100
    cs = cspace_of(cost, resolution=0.2, robot_radius=0.3, cost_weight=2.0)
    assert cs.penalty is not None
    part = np.zeros(cost.shape, bool)
    part[35, 45] = True
    partly = check(cs, part)
    assert partly.penalty is not None and (partly.penalty != cs.penalty).any()
    whole = np.zeros(cost.shape, bool)
    whole[30:40, 40:60] = True
    assert check(cs, whole).penalty is None


def test_random_maps_and_obstacles_are_the_fresh_build():
    # Small maps full of walls: pockets, splits, vanishing regions and lost first cells all happen.
    rng = np.random.default_rng(11)
    for _ in range(60):
        h, w = rng.integers(20, 70, 2)
        cost = np.where(rng.random((h, w)) < 0.08, 100, 0).astype(np.int8)
        cost[rng.random((h, w)) < 0.02] = -1
        cost[rng.random((h, w)) < 0.05] = 40
        cs = ConfigurationSpace(grid_map(cost, 0.2),
                                InflationSettings(robot_radius=float(rng.choice([0.0, 0.1, 0.3])), margin=0.0))
        for _ in range(3):
            extra = np.zeros((h, w), bool)
            j, i = rng.integers(0, h), rng.integers(0, w)
            extra[j:j + rng.integers(1, 8), i:i + rng.integers(1, 8)] = True  # a block
            extra[rng.integers(0, h, 3), rng.integers(0, w, 3)] = True  # and a few cells elsewhere
            cs = check(cs, extra)


def test_no_new_obstacle_cells_give_the_same_c_space(field):
    assert field.with_obstacles(np.zeros(field.obstacle.shape, bool)) is field
    assert field.with_obstacles(field.obstacle) is field


def test_a_region_cut_in_two_while_another_vanishes_is_the_fresh_build():
    # The window's free cells keep their number of pieces (one splits, one goes): the update must
    # still see that the regions changed.
    cost = np.full((30, 40), 100, np.int8)
    cost[10:13, :] = 0  # a corridor
    cost[15:17, 20:22] = 0  # an island
    cs = cspace_of(cost, resolution=0.2, robot_radius=0.0)
    assert cs.component_count == 2
    extra = np.zeros(cost.shape, bool)
    extra[10:13, 20] = True
    extra[15:17, 20:22] = True
    assert check(cs, extra).component_count == 2
