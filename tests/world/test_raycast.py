import math

import numpy as np
import pytest

from reflex_gym.geometry import polygon_to_segments
from reflex_gym.scan import S300_ANGLE_MIN_RAD, S300_ANGLE_STEP_RAD, S300_ANGLES_RAD
from reflex_gym.world.building import building_raster, generate_building
from reflex_gym.world.model import Reflector
from reflex_gym.world.raster import rasterize_world
from reflex_gym.world.raycast import (
    HIT_NONE,
    HIT_REFLECTOR,
    HIT_SHINY,
    HIT_SURFACE,
    FanCaster,
    cast_fan,
    cast_fans,
    segments_block,
)

from ..helpers import square_room_ranges

SQUARE = polygon_to_segments(np.array([[-2, -2], [2, -2], [2, 2], [-2, 2]], float))


def brute_force(ox, oy, angles, max_range, segments, circles):
    """Reference: every beam against every segment and circle, in plain numpy."""
    best = np.full(len(angles), max_range)
    kind = np.full(len(angles), HIT_NONE)
    d = np.column_stack([np.cos(angles), np.sin(angles)])
    for x1, y1, x2, y2 in segments:
        p = np.array([x1 - ox, y1 - oy])
        e = np.array([x2 - x1, y2 - y1])
        den = d[:, 0] * e[1] - d[:, 1] * e[0]
        with np.errstate(divide="ignore", invalid="ignore"):
            r = (p[0] * e[1] - p[1] * e[0]) / den
            u = (p[0] * d[:, 1] - p[1] * d[:, 0]) / den
        ok = (den != 0) & (r > 0) & (u >= 0) & (u <= 1) & (r < best)
        best[ok], kind[ok] = r[ok], HIT_SURFACE
    for cx, cy, rad in circles:
        c = np.array([cx - ox, cy - oy])
        b = d @ c
        disc = b * b - (c @ c - rad * rad)
        with np.errstate(invalid="ignore"):
            r = b - np.sqrt(disc)
        ok = (disc >= 0) & (b > 0) & (r > 0) & (r < best)
        best[ok], kind[ok] = r[ok], HIT_REFLECTOR
    return best, kind


@pytest.mark.parametrize("pose", [(0, 0, 0), (0.5, -1.2, 0.3), (-1.9, 1.9, 3.1), (1.0, 0.0, -2.0)])
def test_square_room_matches_closed_form(pose):
    x, y, th = pose
    r, kind, _ = cast_fan(x, y, th, S300_ANGLE_MIN_RAD, S300_ANGLE_STEP_RAD, 541, 30.0, SQUARE)
    expected = square_room_ranges(x, y, th, S300_ANGLES_RAD, 2.0)
    np.testing.assert_allclose(r, expected, rtol=0, atol=1e-12)
    assert (kind == HIT_SURFACE).all()


def test_full_circle_fan_wraps():
    angles = np.deg2rad(np.arange(0, 360, 0.25))
    r, _, _ = cast_fan(0.3, -0.4, 2.5, 0.0, np.deg2rad(0.25), len(angles), 30.0, SQUARE)
    np.testing.assert_allclose(r, square_room_ranges(0.3, -0.4, 2.5, angles, 2.0), atol=1e-12)


def test_random_scenes_match_brute_force():
    rng = np.random.default_rng(7)
    for _ in range(60):
        segs = rng.uniform(-6, 6, (rng.integers(1, 40), 4))
        circles = np.column_stack([rng.uniform(-6, 6, (5, 2)), rng.uniform(0.02, 0.3, 5)])
        ox, oy = rng.uniform(-3, 3, 2)
        th = rng.uniform(-math.pi, math.pi)
        step = np.deg2rad(rng.choice([0.5, 1.0, 0.1]))
        n = int(rng.integers(10, min(700, int(2 * math.pi / step))))
        amin = rng.uniform(-math.pi, 0)
        angles = th + amin + step * np.arange(n)
        r, kind, _ = cast_fan(ox, oy, th, amin, step, n, 8.0, segs, circles=circles)
        rb, kb = brute_force(ox, oy, angles, 8.0, segs, circles)
        np.testing.assert_allclose(r, rb, rtol=1e-9, atol=1e-9)
        assert np.array_equal(kind, kb)


def test_reflector_sets_exactly_the_beams_that_hit_it():
    # a reflector of 4 cm radius 3 m ahead: hit iff |angle| <= asin(0.04 / 3)
    circles = np.array([[3.0, 0.0, 0.04]])
    r, kind, idx = cast_fan(
        0, 0, 0, S300_ANGLE_MIN_RAD, S300_ANGLE_STEP_RAD, 541, 30.0, SQUARE * 2, circles=circles
    )
    half = math.asin(0.04 / 3.0)
    expected = np.abs(S300_ANGLES_RAD) <= half
    assert expected.sum() == 3  # asin(0.04 / 3) = 0.76 deg: beams at -0.5, 0, +0.5 degree
    assert np.array_equal(kind == HIT_REFLECTOR, expected)
    assert (idx[expected] == 0).all()
    # range to the front surface of the cylinder on the centre beam
    assert r[270] == pytest.approx(3.0 - 0.04, abs=1e-12)


def test_reflector_behind_a_wall_is_not_seen():
    wall = np.array([[1.0, -1.0, 1.0, 1.0]])
    r, kind, _ = cast_fan(0, 0, 0, -0.1, 0.01, 21, 30.0, wall, circles=np.array([[3.0, 0.0, 0.04]]))
    assert not (kind == HIT_REFLECTOR).any()
    np.testing.assert_allclose(r[10], 1.0)


def test_shiny_kind_and_max_range():
    segs = np.array([[5.0, -1.0, 5.0, 1.0], [40.0, -50.0, 40.0, 50.0]])
    r, kind, _ = cast_fan(
        0,
        0,
        0,
        -0.05,
        0.01,
        11,
        29.96,
        segs,
        segment_kinds=np.array([HIT_SHINY, HIT_SURFACE], np.int8),
    )
    assert (kind == HIT_SHINY).all()
    r, kind, _ = cast_fan(0, 0, math.pi / 2, -0.05, 0.01, 11, 29.96, segs)
    assert (kind == HIT_NONE).all() and (r == 29.96).all()


def test_fans_of_360_degrees_or_more_are_refused():
    with pytest.raises(ValueError, match="360"):
        cast_fan(0, 0, 0, 0.0, np.deg2rad(1.0), 361, 30.0, SQUARE)


def test_batch_equals_single():
    poses = np.array([[0, 0, 0], [0.5, 0.5, 1.0], [-1, 1.5, -2.0]])
    rb, kb, _ = cast_fans(poses, S300_ANGLE_MIN_RAD, S300_ANGLE_STEP_RAD, 541, 30.0, SQUARE)
    for i, (x, y, t) in enumerate(poses):
        r, k, _ = cast_fan(x, y, t, S300_ANGLE_MIN_RAD, S300_ANGLE_STEP_RAD, 541, 30.0, SQUARE)
        assert np.array_equal(rb[i], r) and np.array_equal(kb[i], k)


def test_segments_block():
    wall = np.array([[1.0, -1.0, 1.0, 1.0]])
    a = np.array([[0.0, 0.0], [0.0, 0.0], [0.0, 2.0]])
    b = np.array([[2.0, 0.0], [0.5, 0.0], [2.0, 2.0]])
    assert segments_block(a, b, wall).tolist() == [True, False, False]


def test_reflector_across_the_seam_of_a_full_circle_fan():
    # the reflector's arc straddles angle 0 of a 360-degree fan: beams at both ends hit it
    step = np.deg2rad(0.25)
    n = 1440
    circles = np.array([[math.cos(0.01) * 1.0, math.sin(0.01) * 1.0, 0.05]])
    r, kind, _ = cast_fan(0.0, 0.0, 0.0, 0.0, step, n, 30.0, np.zeros((0, 4)), circles=circles)
    rb, kb = brute_force(0.0, 0.0, step * np.arange(n), 30.0, np.zeros((0, 4)), circles)
    assert kind[0] == HIT_REFLECTOR and kind[-1] == HIT_REFLECTOR
    assert np.array_equal(kind, kb)
    np.testing.assert_allclose(r, rb, atol=1e-9)


def test_pixel_walls_of_a_map_are_cast_exactly_from_their_free_side():
    """A SLAM-like floor: thousands of pixel edges, one-sided (solid on the left), cast with
    the fast bearings; every beam's range equals the brute force over two-sided segments."""
    world = generate_building(6)
    pixels = building_raster(6)
    assert world.walls_one_sided and world.segment_one_sided.all()
    seg = world.segments
    # every wall has solid pixels on its left: a point just left of its middle is not free
    raster = rasterize_world(world)
    mid = (seg[:, :2] + seg[:, 2:]) / 2
    e = seg[:, 2:] - seg[:, :2]
    left = mid + 0.01 * np.column_stack([-e[:, 1], e[:, 0]]) / np.linalg.norm(e, axis=1)[:, None]
    right = mid - 0.01 * np.column_stack([-e[:, 1], e[:, 0]]) / np.linalg.norm(e, axis=1)[:, None]
    ly, lx = pixels.frame.cells_of(left)
    ry, rx = pixels.frame.cells_of(right)
    assert not pixels.free[ly, lx].any() and pixels.free[ry, rx].all()
    rng = np.random.default_rng(5)
    iy, ix = np.nonzero(raster.free_connected)
    pick = rng.integers(0, len(iy), 40)
    xy = raster.cell_centres_xy(iy[pick], ix[pick]) + rng.uniform(-0.02, 0.02, (40, 2))
    poses = np.column_stack([xy, rng.uniform(-np.pi, np.pi, 40)])
    r, _, _ = cast_fans(
        poses, S300_ANGLE_MIN_RAD, S300_ANGLE_STEP_RAD, 541, 30.0, seg, None, None,
        world.segment_one_sided,
    )  # fmt: skip
    for p, got in zip(poses, r, strict=True):
        want, _ = brute_force(p[0], p[1], p[2] + S300_ANGLES_RAD, 30.0, seg, np.zeros((0, 3)))
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)


@pytest.mark.parametrize("cell_m", [0.5, 1.0, 3.0])
def test_the_grid_caster_gives_the_ranges_of_the_plain_one_on_big_floors(cell_m):
    """Visiting only the cells a fan can see changes nothing: same ranges, same kinds, over
    poses in the free space and just outside the geometry's box."""
    world = generate_building(10).with_reflectors(
        [Reflector(x, y, 0.04) for x, y in [(3.0, 3.0), (10.2, 5.5), (20.0, 12.0), (25.0, 1.0)]]
    )
    args = (world.segments, world.segment_kinds, world.reflector_circles, world.segment_one_sided)
    caster = FanCaster(*args, cell_m=cell_m)
    assert caster.uses_grid
    raster = rasterize_world(world)
    rng = np.random.default_rng(1)
    iy, ix = np.nonzero(raster.free_connected)
    pick = rng.integers(0, len(iy), 150)
    xy = raster.cell_centres_xy(iy[pick], ix[pick]) + rng.uniform(-0.02, 0.02, (150, 2))
    poses = np.column_stack([xy, rng.uniform(-np.pi, np.pi, 150)])
    x0, y0, x1, y1 = world.bounds
    poses = np.vstack([poses, [[x0 - 0.5, y0 - 0.5, 0.7], [x1 + 2.0, (y0 + y1) / 2, 3.0]]])
    fan = (S300_ANGLE_MIN_RAD, S300_ANGLE_STEP_RAD, 541, 30.0)
    r1, k1, _ = cast_fans(poses, *fan, *args)
    r2, k2, _ = caster.cast_many(poses, *fan)
    assert np.array_equal(r1, r2) and np.array_equal(k1, k2)
    assert (k2 == HIT_REFLECTOR).any()
    one = caster.cast(*poses[3], *fan)
    assert np.array_equal(one[0], r1[3])


def test_a_small_scene_is_cast_without_the_grid():
    caster = FanCaster(SQUARE)
    assert not caster.uses_grid
    r, _, _ = caster.cast(0.0, 0.0, 0.0, 0.0, math.pi / 2, 4, 30.0)
    np.testing.assert_allclose(r, [2.0, 2.0, 2.0, 2.0])
    with pytest.raises(ValueError, match="cell_m"):
        FanCaster(SQUARE, cell_m=0.0)
