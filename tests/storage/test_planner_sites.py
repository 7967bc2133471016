"""The planner's site tables on disk: what is loaded is what would have been built, a bad cache costs only time."""

import numpy as np
import pytest

from robomagellan.functional.planner.cspace import ConfigurationSpace, InflationSettings
from robomagellan.functional.planner.rrt import PlannerSettings, RoutePlanner
from robomagellan.geo.costmap import CostMap
from robomagellan.storage import planner_sites as cache
from robomagellan.storage.files import cache_dir
from robomagellan.storage.planner_sites import PlannerSites


def walled_field() -> CostMap:
    cost = np.zeros((120, 160), np.int8)
    cost[:, 70:74] = 100
    cost[20:30, 70:74] = 0  # one gap
    return CostMap(cost=cost, resolution=0.25)


def build_counter(costmap, inflation, settings):
    builds = []

    def build():
        builds.append(1)
        cs = ConfigurationSpace(costmap, inflation)
        return cs, RoutePlanner(cs, settings)

    return build, builds


def test_a_second_load_gives_the_same_planner_and_the_same_route(tmp_path):
    cm, inflation, settings = walled_field(), InflationSettings(robot_radius=0.3, margin=0.1), PlannerSettings()
    build, builds = build_counter(cm, inflation, settings)
    _, built = PlannerSites(tmp_path).load_or_build(cm, inflation, settings, build)
    _, loaded = PlannerSites(tmp_path).load_or_build(cm, inflation, settings, build)
    assert len(builds) == 1 and list(tmp_path.glob("site-*.pickle"))
    a = built.plan((2.0, 2.0), (37.0, 27.0), np.random.default_rng(4))
    b = loaded.plan((2.0, 2.0), (37.0, 27.0), np.random.default_rng(4))
    assert a.ok and b.ok
    np.testing.assert_array_equal(a.path, b.path)
    np.testing.assert_array_equal(built.cspace.clearance, loaded.cspace.clearance)


def test_the_key_changes_with_the_cells_the_settings_and_the_origin():
    cm, inflation, settings = walled_field(), InflationSettings(robot_radius=0.3), PlannerSettings()
    key = cache.site_key(cm, inflation, settings)
    other_cells = walled_field()
    other_cells.cost[60, 10] = 100
    moved = CostMap(cost=cm.cost, resolution=0.25, origin=(1.0, 0.0, 0.0))
    assert cache.site_key(other_cells, inflation, settings) != key
    assert cache.site_key(cm, InflationSettings(robot_radius=0.31), settings) != key
    assert cache.site_key(cm, inflation, PlannerSettings(max_iterations=7)) != key
    assert cache.site_key(moved, inflation, settings) != key
    assert cache.site_key(walled_field(), InflationSettings(robot_radius=0.3), PlannerSettings()) == key


@pytest.mark.parametrize("content", [b"", b"not a pickle at all", cache._MAGIC + b"\x80\x05truncated",
                                     cache._MAGIC + cache._HEADER.pack(10**9, 1) + bytes(16)])
def test_a_damaged_cache_file_is_rebuilt_and_replaced(tmp_path, content, caplog):
    cm, inflation, settings = walled_field(), InflationSettings(robot_radius=0.3), PlannerSettings()
    key = cache.site_key(cm, inflation, settings)
    (tmp_path / f"site-{key}.pickle").write_bytes(content)
    build, builds = build_counter(cm, inflation, settings)
    cs, _ = PlannerSites(tmp_path).load_or_build(cm, inflation, settings, build)
    assert len(builds) == 1 and cs.free.any()
    PlannerSites(tmp_path).load_or_build(cm, inflation, settings, build)
    assert len(builds) == 1  # the rebuilt site replaced the damaged file


def test_an_unwritable_cache_directory_only_costs_the_build(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("a file where the directory should be")
    cm, inflation, settings = walled_field(), InflationSettings(robot_radius=0.3), PlannerSettings()
    build, builds = build_counter(cm, inflation, settings)
    for _ in range(2):
        cs, _ = PlannerSites(blocker / "cache").load_or_build(cm, inflation, settings, build)
    assert len(builds) == 2 and cs.free.any()


def test_an_empty_environment_variable_turns_the_cache_off(monkeypatch):
    monkeypatch.setenv("ROBOMAGELLAN_CACHE", "")
    assert cache_dir() is None
    monkeypatch.setenv("ROBOMAGELLAN_CACHE", "/some/where")
    assert str(cache_dir()) == "/some/where"


def test_only_the_most_recent_sites_are_kept(tmp_path):
    cm, settings = walled_field(), PlannerSettings()
    radii = [0.20 + 0.01 * k for k in range(cache.KEEP + 3)]
    keys = []
    for r in radii:  # each inflation radius is another site
        inflation = InflationSettings(robot_radius=r)
        key = cache.site_key(cm, inflation, settings)
        keys.append(key)
        build, _ = build_counter(cm, inflation, settings)
        PlannerSites(tmp_path).load_or_build(cm, inflation, settings, build)
    kept = {p.name for p in tmp_path.glob("site-*.pickle")}
    assert kept == {f"site-{k}.pickle" for k in keys[-cache.KEEP:]}


def test_loaded_arrays_are_the_runs_own_to_write(tmp_path):
    """The arrays are mapped copy-on-write: writing one changes neither the file nor the next load."""
    cm, inflation, settings = walled_field(), InflationSettings(robot_radius=0.3), PlannerSettings()
    build, builds = build_counter(cm, inflation, settings)
    built, _ = PlannerSites(tmp_path).load_or_build(cm, inflation, settings, build)
    first, _ = PlannerSites(tmp_path).load_or_build(cm, inflation, settings, build)
    assert len(builds) == 1
    first.blocked[:] = True
    again, _ = PlannerSites(tmp_path).load_or_build(cm, inflation, settings, build)
    np.testing.assert_array_equal(again.blocked, built.blocked)
    assert first.blocked.all() and not again.blocked.all()


def test_the_typed_tables_go_out_of_band_and_come_back_typed(tmp_path):
    """The C-space's, passages' and roadmap's typed arrays are stored as mapped buffers, not inline in the
    pickle (which copies them twice on loading), and load back as the same typed arrays."""
    import array
    import struct

    cm, inflation, settings = walled_field(), InflationSettings(robot_radius=0.3), PlannerSettings()
    build, _ = build_counter(cm, inflation, settings)
    _, built = PlannerSites(tmp_path).load_or_build(cm, inflation, settings, build)
    _, loaded = PlannerSites(tmp_path).load_or_build(cm, inflation, settings, build)
    pairs = [(built.cspace._safe, loaded.cspace._safe), (built.passages.cells, loaded.passages.cells),
             (built.roadmap._chain_cells, loaded.roadmap._chain_cells)]
    for a, b in pairs:
        assert isinstance(b, array.array) and b.typecode == a.typecode and b == a
    (path,) = tmp_path.glob("site-*.pickle")
    data = path.read_bytes()
    inline, _ = struct.unpack_from("<QQ", data, len(cache._MAGIC))
    assert inline < sum(len(a) * a.itemsize for a, _ in pairs) / 4
