"""Casting on the pixels of a map-derived world: the same hits as the segment caster."""

import dataclasses
import math
import threading
from pathlib import Path

import numpy as np
import pytest

from reflex_gym.geometry import GridFrame, Pose2D
from reflex_gym.scan import S300_ANGLE_MIN_RAD, S300_ANGLE_STEP_RAD, S300_NUM_BEAMS
from reflex_gym.sim.s300 import SimulatedS300
from reflex_gym.world.generate import generate_world
from reflex_gym.world.load import load_world
from reflex_gym.world.model import Reflector
from reflex_gym.world.pixel_raycast import PixelWalls, quadrant_squares
from reflex_gym.world.raster import rasterize_world
from reflex_gym.world.raycast import HIT_NONE, HIT_REFLECTOR, HIT_SURFACE, FanCaster, cast_fans
from reflex_gym.world.rosmap import world_from_solid

MAPS = Path(__file__).resolve().parents[2] / "bench" / "maps"
FAN = (S300_ANGLE_MIN_RAD, S300_ANGLE_STEP_RAD, S300_NUM_BEAMS, 30.0)


def _casters(world):
    args = (world.segments, world.segment_kinds, world.reflector_circles, world.segment_one_sided)
    return args, FanCaster(*args, pixels=world.pixel_walls)


def _free_poses(world, n, seed):
    raster = rasterize_world(world)
    rng = np.random.default_rng(seed)
    iy, ix = np.nonzero(raster.free_connected)
    pick = rng.integers(0, len(iy), n)
    xy = raster.cell_centres_xy(iy[pick], ix[pick]) + rng.uniform(-0.024, 0.024, (n, 2))
    return np.column_stack([xy, rng.uniform(-np.pi, np.pi, n)])


def test_quadrant_squares_of_a_small_room():
    """A 4 x 3 free room in a solid frame: from its lower-left pixel the largest free square
    towards +x +y has side 3 (the room's height), from its upper-right one towards -x -y
    also 3, and towards +x +y 1 (the pixel itself); solid pixels have 0."""
    solid = np.ones((5, 6), bool)
    solid[1:4, 1:5] = False
    q = quadrant_squares(solid)
    assert q.shape == (5, 6, 4) and q.dtype == np.uint8
    assert (q[solid] == 0).all()
    assert q[1, 1, 0] == 3  # +x +y
    assert q[3, 4, 3] == 3  # -x -y
    assert q[3, 4, 0] == 1
    assert q[1, 4, 1] == 3  # -x +y from the lower-right pixel
    assert q[2, 2, 0] == 2
    # every stored square is free, and one pixel more is not
    for iy, ix in zip(*np.nonzero(~solid), strict=True):
        for quad in range(4):
            side = int(q[iy, ix, quad])
            sx, sy = (-1 if quad & 1 else 1), (-1 if quad & 2 else 1)
            ys = sorted([iy, iy + sy * (side - 1)])
            xs = sorted([ix, ix + sx * (side - 1)])
            assert not solid[ys[0] : ys[1] + 1, xs[0] : xs[1] + 1].any()


@pytest.mark.parametrize("seed", [3, 10])
def test_a_building_cast_on_its_pixels_hits_what_the_segments_give(seed):
    """Over poses in the free space of a generated building (ragged SLAM-like walls, specks,
    leaks) with its reflectors: the same ranges to 1e-9 m, the same kinds, and the same
    segment or reflector wherever the hit is not a corner two surfaces share."""
    world = generate_world("building", seed, place=True)
    assert world.pixel_walls is not None and len(world.reflectors) > 50
    args, caster = _casters(world)
    assert caster.pixel_scene is not None
    poses = _free_poses(world, 200, seed)
    r1, k1, i1 = cast_fans(poses, *FAN, *args)
    r2, k2, i2 = caster.cast_many(poses, *FAN)
    np.testing.assert_allclose(r2, r1, rtol=0, atol=1e-9)
    assert np.array_equal(k2, k1)
    assert (k2 == HIT_REFLECTOR).sum() > 100
    same = i1 == i2
    # a different index only where the range ends on a pixel corner (both edges meet there)
    for p, k in zip(*np.nonzero(~same), strict=True):
        a = poses[p, 2] + FAN[0] + FAN[1] * k
        end = poses[p, :2] + r2[p, k] * np.array([math.cos(a), math.sin(a)])
        f = world.pixel_walls.frame
        lattice = (end - [f.origin_x_m, f.origin_y_m]) / f.resolution_m
        assert np.abs(lattice - np.round(lattice)).max() < 1e-6
    assert same.mean() > 0.999
    # one fan at a time gives the same as the batch
    one = caster.cast(*poses[7], *FAN)
    assert np.array_equal(one[0], r2[7]) and np.array_equal(one[2], i2[7])


def test_beams_beyond_the_range_and_a_full_circle_fan():
    """A long free corridor: beams along it end at max range with no hit, a 360 degree fan
    sees a reflector across its seam, like the segment caster."""
    solid = np.ones((12, 400), bool)
    solid[4:8, 1:399] = False  # 0.2 m x 19.9 m corridor at 5 cm
    frame = GridFrame(12, 400, 0.05, 0.0, 0.0)
    world = world_from_solid(solid, frame, Pose2D(0.5, 0.3, 0.0), "corridor", "test")
    world = world.with_reflectors([Reflector(0.8, 0.3, 0.06)])
    args, caster = _casters(world)
    for max_range in (5.0, 30.0):
        n = 720
        fan = (-math.pi, 2 * math.pi / n, n, max_range)
        got = caster.cast(0.35, 0.3, 0.0, *fan)
        want = cast_fans(np.array([[0.35, 0.3, 0.0]]), *fan, *args)
        np.testing.assert_allclose(got[0], want[0][0], rtol=0, atol=1e-9)
        assert np.array_equal(got[1], want[1][0])
    # ahead: the reflector; behind (beam 0, across the seam from beam n - 1): the end wall
    got = caster.cast(0.35, 0.3, 0.0, -math.pi, 2 * math.pi / 720, 720, 30.0)
    assert got[1][360] == HIT_REFLECTOR and got[0][360] == pytest.approx(0.8 - 0.03 - 0.35)
    assert got[1][0] == HIT_SURFACE and got[0][0] == pytest.approx(0.35 - 0.05)
    far = caster.cast(0.35, 0.25, 0.0, 0.0, 0.01, 1, 5.0)  # along the corridor, 5 m range
    assert far[1][0] == HIT_NONE and far[0][0] == 5.0


def test_a_fan_from_outside_the_free_pixels_falls_back_to_the_segments():
    world = generate_world("building", 4, place=False)
    args, caster = _casters(world)
    x0, y0, x1, y1 = world.bounds
    solid_iy, solid_ix = np.nonzero(world.pixel_walls.solid)
    inside_wall = world.pixel_walls.frame.centre_of(int(solid_iy[0]), int(solid_ix[0]))
    poses = np.array(
        [[x0 - 1.0, y0 - 1.0, 0.5], [x1 + 3.0, (y0 + y1) / 2, 3.0], [*inside_wall, 1.0]]
    )
    r1, k1, _ = cast_fans(poses, *FAN, *args)
    r2, k2, _ = caster.cast_many(poses, *FAN)
    assert np.array_equal(r1, r2) and np.array_equal(k1, k2)


def test_segments_that_are_not_the_rasters_walls_are_refused():
    world = generate_world("building", 4, place=False)
    seg = world.segments
    with pytest.raises(ValueError, match=r"cover .* pixel edges"):
        FanCaster(seg[:-3], None, None, np.ones(len(seg) - 3, bool), pixels=world.pixel_walls)
    moved = seg.copy()
    moved[0] += 0.013
    with pytest.raises(ValueError, match=r"1 of .* segments are not runs of pixel edges"):
        FanCaster(moved, None, None, np.ones(len(seg), bool), pixels=world.pixel_walls)
    with pytest.raises(ValueError, match="one-sided"):
        FanCaster(seg, None, None, None, pixels=world.pixel_walls)
    with pytest.raises(ValueError, match=r"solid must be \(H, W\)"):
        PixelWalls(np.zeros((3, 4), bool), GridFrame(4, 3, 0.05, 0.0, 0.0))


def test_the_simulated_s300_casts_map_worlds_on_their_pixels():
    building = generate_world("building", 2, place=True)
    assert SimulatedS300(building)._caster.pixel_scene is not None
    drawn = load_world("thesis-corridor")
    assert drawn.pixel_walls is None
    assert SimulatedS300(drawn)._caster.pixel_scene is None
    # a world whose walls were replaced keeps no stale raster: it is refused, not misread
    replaced = dataclasses.replace(building, walls=building.walls[:-1])
    with pytest.raises(ValueError, match="not its walls"):
        SimulatedS300(replaced)


def test_beams_through_pixel_corners_end_on_the_walls():
    """The AWS bookstore map's start pose is a pixel's centre with heading 0, so the beams at
    multiples of 45 degrees pass exactly through lattice corners. Every beam ends, on what
    the segment caster hits. Before, the beam at -135 degrees met a corner beside a wall and
    stepped back and forth between two pixels forever (the cast runs in a thread here, so a
    loop fails the test instead of hanging it)."""
    world = load_world(MAPS / "aws_bookstore" / "bookstore.yaml", place_reflectors=False)
    start = world.start_pose
    f = world.pixel_walls.frame
    assert ((start.x_m - f.origin_x_m) / f.resolution_m) % 1.0 == 0.5
    args, caster = _casters(world)
    pose = np.array([[start.x_m, start.y_m, start.heading_rad]])
    result = {}
    worker = threading.Thread(
        target=lambda: result.update(got=caster.cast_many(pose, *FAN)), daemon=True
    )
    worker.start()
    worker.join(timeout=30.0)
    assert not worker.is_alive(), "the cast did not end"
    want = cast_fans(pose, *FAN, *args)
    np.testing.assert_allclose(result["got"][0], want[0], rtol=0, atol=1e-9)
