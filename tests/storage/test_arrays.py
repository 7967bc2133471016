"""The simulator's disk cache gives back what would have been built, and never stops a run.

And the camera's noise patterns it keeps are those the renderer drew
itself, frame by frame, when it had no cache; frames are the same with the
cache off, being filled, and read.
"""

import numpy as np

from robomagellan.storage import arrays as disk_cache
from robomagellan.sim.camera import CameraRenderer, noise_patterns
from robomagellan.sim.course import load_course
from robomagellan.robot import load_robot


class Builds:
    def __init__(self, array):
        self.array, self.calls = array, 0

    def __call__(self):
        self.calls += 1
        return self.array.copy()


def test_the_second_ask_loads_what_the_first_built(tmp_path):
    build = Builds(np.arange(60, dtype=np.uint8).reshape(3, 4, 5))
    first = disk_cache.load_or_build("thing", ((3, 4, 5), 1.5), build, tmp_path)
    again = disk_cache.load_or_build("thing", ((3, 4, 5), 1.5), build, tmp_path)
    assert build.calls == 1
    np.testing.assert_array_equal(again, build.array)
    assert again.dtype == build.array.dtype and first.shape == again.shape
    # another key is another array
    disk_cache.load_or_build("thing", ((3, 4, 5), 2.5), build, tmp_path)
    assert build.calls == 2


def test_a_truncated_file_is_rebuilt_and_an_unwritable_directory_only_costs_the_build(tmp_path):
    build = Builds(np.ones((50, 50), np.float32))
    disk_cache.load_or_build("thing", (1,), build, tmp_path)
    (path,) = tmp_path.glob("thing-*.npy")
    path.write_bytes(path.read_bytes()[:100])
    np.testing.assert_array_equal(disk_cache.load_or_build("thing", (1,), build, tmp_path), build.array)
    assert build.calls == 2
    np.testing.assert_array_equal(disk_cache.load_or_build("thing", (1,), build, tmp_path), build.array)
    assert build.calls == 2  # stored whole again
    blocked = tmp_path / "file"
    blocked.write_text("not a directory")
    np.testing.assert_array_equal(disk_cache.load_or_build("thing", (1,), build, blocked / "sub"), build.array)


def test_an_empty_cache_variable_turns_it_off(monkeypatch):
    monkeypatch.setenv("ROBOMAGELLAN_CACHE", "")
    assert disk_cache.cache_dir() is None
    build = Builds(np.zeros(3))
    disk_cache.load_or_build("thing", (), build)
    disk_cache.load_or_build("thing", (), build)
    assert build.calls == 2


def test_noise_patterns_are_the_ones_the_renderer_drew_itself():
    shape, sigma, count = (24, 32, 3), 4.0, 6
    gen = np.random.default_rng(12345)
    patterns = noise_patterns(shape, sigma, count)
    for i in range(count):  # as the renderer drew them before they were kept
        n = gen.normal(0.0, sigma, shape)
        np.testing.assert_array_equal(patterns[i, 0], np.clip(n, 0, 255).astype(np.uint8))
        np.testing.assert_array_equal(patterns[i, 1], np.clip(-n, 0, 255).astype(np.uint8))


def test_renderers_with_and_without_the_cache_draw_the_same_frames(tmp_path, monkeypatch):
    course, camera = load_course("fine_approach"), load_robot("bruce").camera
    pose = (course.start.place.x, course.start.place.y, 0.3)
    frames = []
    for directory in ("", str(tmp_path), str(tmp_path)):  # off, building, loading
        monkeypatch.setenv("ROBOMAGELLAN_CACHE", directory)
        renderer = CameraRenderer(course, camera, rng=np.random.default_rng(4))
        frames.append([renderer.render(pose, [], [])[0] for _ in range(8)])
    assert len(list(tmp_path.glob("camera-noise-*.npy"))) == 1
    assert len(list(tmp_path.glob("camera-background-*.npy"))) == 1
    for other in frames[1:]:
        for a, b in zip(frames[0], other):
            np.testing.assert_array_equal(a, b)
