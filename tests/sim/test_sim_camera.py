"""The camera draws the cone where it is, at its size, hides it behind walls, and renders distractors and light.

Orange is found the way a detector would: an OpenCV HSV threshold on the
rendered image, never by asking the renderer.
"""

import dataclasses
import math

import cv2
import numpy as np
import pytest
from .simkit import start, write_course

from robomagellan.executive import topics
from robomagellan.runtime.messages import Image
from robomagellan.sim.camera import CameraModel, CameraRenderer
from robomagellan.sim.course import CONE_HEIGHT, load_course
from robomagellan.robot import load_robot
from robomagellan.sim.world import World


def orange_mask(img: np.ndarray) -> np.ndarray:
    hsv = cv2.cvtColor(img, cv2.COLOR_RGB2HSV)
    return cv2.inRange(hsv, (3, 150, 110), (22, 255, 255)) > 0


def scene(course_name, robot="pioneer3at", pose=None, **lighting):
    course = load_course(course_name)
    profile = load_robot(robot)
    world = World(course, profile)
    renderer = CameraRenderer(course, profile.camera, rng=np.random.default_rng(0))
    if lighting:
        renderer.set_lighting(dataclasses.replace(course.lighting, **lighting))
    img, truth = renderer.render(pose or world.pose(), world.cones, world.movers)
    return img, truth, renderer.model, world


def cone_course(tmp_path, cone_x, walls=(), extra=""):
    return write_course(tmp_path / f"c{cone_x}", "start: {x: 5.0, y: 10.0, heading: 90}\n"
                        f"cones:\n  - {{name: final, x: {cone_x}, y: 10.0, final: true}}\n" + extra, walls=walls)


def test_the_cone_is_orange_pixels_at_its_true_bearing_and_size():
    img, truth, model, _ = scene("fine_approach")
    (cone,) = truth.cones
    assert cone.visible and cone.visible_fraction == 1.0
    assert cone.distance == pytest.approx(6.0 - 0.18, abs=0.05)  # from the camera, 0.18 m ahead of the centre
    mask = orange_mask(img)
    rows, cols = np.nonzero(mask)
    assert len(cols) > 60
    # Where: the blob's centre column is at the cone's bearing (20 degrees right, seen from the camera).
    assert model.bearing_of(cols.mean() + 0.5) == pytest.approx(cone.bearing, abs=math.radians(1.0))
    assert cone.bearing == pytest.approx(-math.radians(20), abs=math.radians(1.5))
    # How big: its height in pixels is f h / d for an 18-inch cone at that distance.
    height_px = rows.max() - rows.min() + 1
    expected = model.f * CONE_HEIGHT / (cone.distance * math.cos(cone.bearing))
    assert height_px == pytest.approx(expected, rel=0.15)
    # Its foot is on the ground where the camera model says the ground is at that distance.
    assert model.ground_distance(rows.max()) == pytest.approx(cone.distance * math.cos(cone.bearing), rel=0.1)
    u0, v0, u1, v1 = cone.bbox
    assert u0 <= cols.min() and cols.max() <= u1 and v0 <= rows.min() + 1 and rows.max() <= v1 + 1


def test_a_nearer_cone_is_bigger_in_proportion(tmp_path):
    sizes = {}
    for x in (8.0, 11.0):  # 3 and 6 m ahead of the robot's centre
        course = load_course(cone_course(tmp_path, x))
        profile = load_robot("pioneer3at")
        world = World(course, profile)
        img, truth = CameraRenderer(course, profile.camera).render(world.pose(), world.cones, world.movers)
        rows, _ = np.nonzero(orange_mask(img))
        sizes[x] = (rows.max() - rows.min() + 1, truth.cones[0].distance)
    (h3, d3), (h6, d6) = sizes[8.0], sizes[11.0]
    assert h3 / h6 == pytest.approx(d6 / d3, rel=0.1)


def test_a_cone_behind_a_wall_is_not_drawn_and_not_visible(tmp_path):
    course = load_course(cone_course(tmp_path, 12.0, walls=((9.0, 8.0, 9.6, 12.0),)))
    profile = load_robot("bruce")
    world = World(course, profile)
    img, truth = CameraRenderer(course, profile.camera).render(world.pose(), world.cones, world.movers)
    assert not truth.cones[0].visible and truth.cones[0].visible_fraction == 0.0
    assert orange_mask(img).sum() == 0


def test_a_cone_out_of_the_field_of_view_is_not_drawn(tmp_path):
    course = load_course(cone_course(tmp_path, 12.0))
    profile = load_robot("bruce")
    world = World(course, profile)
    x, y, _ = world.pose()
    img, truth = CameraRenderer(course, profile.camera).render((x, y, math.radians(90)), world.cones, world.movers)
    assert not truth.cones[0].visible and truth.cones[0].bbox is None
    assert orange_mask(img).sum() == 0


def test_distractors_are_orange_too_so_a_detector_must_judge_shape():
    img, truth, _, _ = scene("distractors")
    mask = orange_mask(img)
    kinds = {d.kind for d in truth.orange_things}
    assert {"obstacle", "banner"} <= kinds
    for thing in truth.orange_things:
        u0, v0, u1, v1 = thing.bbox
        assert mask[v0:v1 + 1, u0:u1 + 1].sum() > 10, thing
    # Several separate orange blobs, and the cone is only one (small) of them.
    count, labels, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8))
    big = [s for s in stats[1:] if s[cv2.CC_STAT_AREA] > 15]
    assert len(big) >= 4
    (cone,) = truth.cones
    u0, v0, u1, v1 = cone.bbox
    assert mask[v0:v1 + 1, u0:u1 + 1].sum() < 0.25 * mask.sum()


def test_a_person_in_an_orange_shirt_is_orange_above_the_ground():
    course = load_course("distractors")
    profile = load_robot("pioneer3at")
    world = World(course, profile)
    person = world.movers[0]
    px, py = person.position
    # Stand 5 m south of the person, looking at them.
    img, truth = CameraRenderer(course, profile.camera).render((px, py - 5.0, math.radians(90)), world.cones,
                                                                world.movers)
    shirt = next(t for t in truth.orange_things if t.kind == "person")
    u0, v0, u1, v1 = shirt.bbox
    mask = orange_mask(img)
    assert mask[v0:v1 + 1, u0:u1 + 1].mean() > 0.5
    ground_row = CameraModel.from_spec(profile.camera).project(5.0, 0.0, 0.0)[1]
    assert v1 < ground_row - 10  # the orange is not on the ground: legs below it


def test_lighting_changes_brightness_and_colour():
    base, _, _, _ = scene("fine_approach")
    dim, _, _, _ = scene("fine_approach", brightness=0.5)
    warm, _, _, _ = scene("fine_approach", color_temperature=3000.0)
    assert dim.mean() == pytest.approx(0.5 * base.mean(), rel=0.1)
    ratio = lambda im: im[..., 0].mean() / im[..., 2].mean()  # red over blue
    assert ratio(warm) > 1.5 * ratio(base)
    # Under warm evening light the cone is still orange to an HSV threshold.
    assert orange_mask(warm).sum() > 30


def test_shadows_darken_the_ground_beside_the_cone_only():
    # Sun low in the east: the shadow falls west, across the view of a camera looking north.
    lit, truth, _, _ = scene("fine_approach", shadows=False, sun_elevation=20.0, sun_azimuth=90.0)
    shaded, _, _, _ = scene("fine_approach", shadows=True, sun_elevation=20.0, sun_azimuth=90.0)
    diff = np.abs(lit.astype(int) - shaded.astype(int)).sum(axis=2) > 30
    rows, cols = np.nonzero(diff)
    assert len(rows) > 20
    u0, v0, u1, v1 = truth.cones[0].bbox
    # On the ground at the cone's foot, and to its left (west).
    assert rows.min() >= v1 - 6 and rows.max() <= v1 + 6
    assert cols.max() <= u1 + 1 and cols.mean() < (u0 + u1) / 2


def test_frames_go_on_the_bus_at_the_camera_rate_with_their_truth(tmp_path):
    drive = start(cone_course(tmp_path, 11.0), "bruce")
    frames = drive.runtime.bus.subscribe(topics.CAMERA_IMAGE, Image, maxlen=100)
    drive.run(1.0, lambda t: None)
    got = frames.drain()
    assert len(got) == 16  # 15 Hz for 1 s, t = 0 included
    img = got[-1]
    assert img.data.shape == (240, 320, 3) and img.data.dtype == np.uint8
    assert img.horizontal_fov == pytest.approx(math.radians(62.2))
    truth = drive.backend.truth.frame_at(img.stamp)
    assert truth is not None and truth.cones[0].visible


def test_the_same_seed_renders_the_same_frames(tmp_path):
    course = cone_course(tmp_path, 11.0)

    def last_frame(seed):
        drive = start(course, "bruce", seed=seed)
        drive.runtime.bus.subscribe(topics.CAMERA_IMAGE, Image, maxlen=1)  # rendered for subscribers only
        drive.run(0.5, lambda t: (0.3, 0.1))
        return drive.runtime.bus.latest(topics.CAMERA_IMAGE).message.data

    a, b, c = last_frame(4), last_frame(4), last_frame(5)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)  # the sensor noise differs with the seed


def test_the_course_can_change_the_light_during_the_run(tmp_path):
    course = cone_course(tmp_path, 11.0, extra="lighting:\n  brightness: 1.0\n"
                         "  changes:\n    - {at: 0.5, brightness: 0.4, color_temperature: 3500}\n")
    drive = start(course, "bruce")
    frames = drive.runtime.bus.subscribe(topics.CAMERA_IMAGE, Image, maxlen=100)
    drive.run(1.0, lambda t: None)
    got = frames.drain()
    before = [f.data.mean() for f in got if f.stamp < 0.5]
    after = [f.data.mean() for f in got if f.stamp > 0.5]
    assert min(before) > 2.0 * max(after)


def _rasterise_on_the_whole_grid(renderer, o, lethal, heights, colors):
    """The obstacle filled over the whole grid (the general path the windowed fill must match)."""
    from robomagellan.sim.camera import obstacle_outline

    pts = obstacle_outline(o)
    costmap = renderer.course.site.costmap
    gx, gy = costmap.world_to_grid(pts[:, 0], pts[:, 1])
    mask = np.zeros(lethal.shape, np.uint8)
    cv2.fillPoly(mask, [np.round(np.stack([gx, gy], axis=1) * 8).astype(np.int32)], 1, cv2.LINE_8, 3)
    if not mask.any():
        i, j = costmap.world_to_cell(o.place.x, o.place.y)
        mask[int(j), int(i)] = 1
    m = mask.astype(bool)
    lethal[m] = True
    heights[m] = min(255, int(round(o.height * 10)))
    colors[m] = o.color


def test_obstacles_filled_in_a_window_match_the_whole_grid_fill():
    course = load_course("default")
    renderer = CameraRenderer(course, load_robot("bruce").camera)
    site = course.site
    (x_lo, y_lo), (x_hi, y_hi) = np.min(list(site.costmap.image_corners_map().values()), axis=0), \
        np.max(list(site.costmap.image_corners_map().values()), axis=0)
    base = course.obstacles[0] if course.obstacles else None
    rng = np.random.default_rng(11)
    specs = []
    for k in range(40):
        x, y = rng.uniform(x_lo - 1.0, x_hi + 1.0), rng.uniform(y_lo - 1.0, y_hi + 1.0)
        if k % 5 == 0:  # hugging the map's edge
            x = x_lo + rng.uniform(-0.3, 0.3)
        shape = "cylinder" if k % 3 == 0 else "box"
        size = 0.05 if k % 4 == 0 else rng.uniform(0.3, 6.0)  # thinner than a cell, or not
        specs.append(dataclasses.replace(base, name=f"o{k}", shape=shape, place=dataclasses.replace(base.place, x=x, y=y),
                                         theta=rng.uniform(-3, 3), length=size, width=size * 0.6,
                                         height=rng.uniform(0.2, 3.0), color=(k, 2 * k, 3 * k)))
    for spec in specs:
        i, j = site.costmap.world_to_cell(spec.place.x, spec.place.y)
        if not (0 <= int(i) < renderer._gw and 0 <= int(j) < renderer._gh):
            continue  # off the map: the course loader refuses such obstacles
        grids = [(site.lethal.copy(), site.heights_dm.copy(), site.colors.copy()) for _ in range(2)]
        renderer._rasterise(spec, *grids[0])
        _rasterise_on_the_whole_grid(renderer, spec, *grids[1])
        for ours, reference in zip(*grids):
            np.testing.assert_array_equal(ours, reference)


def test_an_obstacles_cached_outline_cannot_be_changed_by_one_of_its_callers():
    from robomagellan.sim.camera import obstacle_outline

    course = next(c for c in ("default", "distractors", "three_cones") if load_course(c).obstacles)
    o = load_course(course).obstacles[0]
    first = obstacle_outline(o)
    with pytest.raises(ValueError):
        first[0, 0] += 1.0  # the cache hands this very array to the next caller
    assert obstacle_outline(o) is first
