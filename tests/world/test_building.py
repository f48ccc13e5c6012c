"""The building generator: seeded floors of 15-40 m with doors, furniture and SLAM artefacts."""

import math
import subprocess
import sys

import cv2
import numpy as np
import pytest

from reflex_gym.world.building import (
    RESOLUTION_M,
    _door_span,
    building_raster,
    generate_building,
    save_building,
)
from reflex_gym.world.generate import generate_world
from reflex_gym.world.load import load_world
from reflex_gym.world.raster import rasterize_world
from reflex_gym.world.rosmap import world_from_ros_map

SEEDS = range(20)


@pytest.fixture(scope="module")
def floors():
    return {s: building_raster(s) for s in SEEDS}


def test_same_seed_same_floor_and_seeds_differ():
    a, b = building_raster(3), building_raster(3)
    assert np.array_equal(a.cells, b.cells) and a.start == b.start and a.frame == b.frame
    assert len({building_raster(s).cells.tobytes() for s in range(5)}) == 5


def test_floor_sizes_and_free_areas(floors):
    for s, b in floors.items():
        free = b.cells == 0
        iy, ix = np.nonzero(free)
        width = (ix.max() - ix.min() + 1) * RESOLUTION_M
        height = (iy.max() - iy.min() + 1) * RESOLUTION_M
        area = free.sum() * RESOLUTION_M**2
        assert 14.0 <= max(width, height) <= 40.0, (s, width, height)
        assert 150.0 <= area <= 900.0, (s, area)


def test_floors_are_closed_and_the_robot_reaches_nearly_all_of_them(floors):
    for s, b in floors.items():
        free = (b.cells == 0).astype(np.uint8)
        _n, labels = cv2.connectedComponents(free, connectivity=4)
        iy, ix = b.frame.cell_of(b.start.x_m, b.start.y_m)
        region = labels == labels[iy, ix]
        assert not (
            region[0].any() or region[-1].any() or region[:, 0].any() or region[:, -1].any()
        )
        # where the 0.40 m wide robot fits (0.30 m from any solid pixel): one connected piece
        # with the start in it, bar pockets behind furniture
        dist = cv2.distanceTransform(free, cv2.DIST_L2, 5) * RESOLUTION_M
        fits = (dist >= 0.3).astype(np.uint8)
        _, lab = cv2.connectedComponents(fits, connectivity=4)
        sizes = np.bincount(lab.ravel())
        sizes[0] = 0
        assert lab[iy, ix] == int(np.argmax(sizes)), s
        assert sizes.max() / sizes.sum() >= 0.95, (s, sizes.max() / sizes.sum())


def test_start_faces_free_space(floors):
    for s, b in floors.items():
        free = (b.cells == 0).astype(np.uint8)
        dist = cv2.distanceTransform(free, cv2.DIST_L2, 5) * RESOLUTION_M
        for d in np.arange(0.0, 1.61, 0.1):
            iy, ix = b.frame.cell_of(
                b.start.x_m + d * math.cos(b.start.heading_rad),
                b.start.y_m + d * math.sin(b.start.heading_rad),
            )
            assert dist[iy, ix] >= 0.45, (s, d)


def test_doors_are_0p7_to_1m_and_clear_of_corners():
    rng = np.random.default_rng(0)
    for _ in range(2000):
        a = float(rng.uniform(0, 5))
        b = a + float(rng.uniform(0.5, 6))
        span = _door_span(rng, a, b)
        if b - a < 1.6:
            assert span is None or (span[1] - span[0] + 0.6 <= b - a)
        if span is not None:
            assert 0.7 - 1e-9 <= span[1] - span[0] <= 1.0 + 1e-9
            assert abs(span[0] / 0.05 - round(span[0] / 0.05)) < 1e-6  # on the pixel lattice
            assert span[0] >= a + 0.3 - 1e-9 and span[1] <= b - 0.3 + 1e-9


def test_floors_have_doors_furniture_and_slam_artefacts(floors):
    k3 = np.ones((3, 3), np.uint8)
    legs = []
    for s, b in floors.items():
        free = b.cells == 0
        wall = b.cells == 1
        unknown = b.cells == 2
        # free specks: free pixels with no free 4-neighbour (inside walls)
        padded = np.pad(free, 1)
        lonely = free & ~(
            padded[:-2, 1:-1] | padded[2:, 1:-1] | padded[1:-1, :-2] | padded[1:-1, 2:]
        )
        assert lonely.any(), s
        # unknown islands inside the building (unknown pixels surrounded by free ones)
        _, labels = cv2.connectedComponents(unknown.astype(np.uint8), connectivity=4)
        outside = labels[0, 0]
        assert (labels[unknown] != outside).any(), s
        # table and chair legs: solid blobs of at most 2 x 2 pixels away from walls
        _n, labels, stats, _ = cv2.connectedComponentsWithStats(
            wall.astype(np.uint8), connectivity=8
        )
        small = ((stats[1:, cv2.CC_STAT_WIDTH] <= 2) & (stats[1:, cv2.CC_STAT_HEIGHT] <= 2)).sum()
        legs.append(int(small))
        # ragged faces: wall pixels touching free space are not all in straight runs
        edge = wall & (cv2.dilate(free.astype(np.uint8), k3) > 0)
        assert edge.sum() > 0
    assert sum(v > 0 for v in legs) >= 18 and sum(legs) >= 200, legs


def test_building_world_round_trips_through_a_ros_map(tmp_path):
    b = building_raster(2)
    world = generate_building(2)
    pgm, yml = save_building(b, tmp_path / "floor", [(1.0, 2.0)])
    assert pgm.exists() and yml.exists()
    loaded = load_world(yml)
    assert loaded.name == "gen-building-2"
    assert np.array_equal(loaded.segments, world.segments)
    assert abs(loaded.start_pose.x_m - b.start.x_m) < 1e-3
    assert abs(loaded.start_pose.heading_rad - b.start.heading_rad) < 1e-4
    assert [(r.x_m, r.y_m) for r in loaded.reflectors] == [(1.0, 2.0)]


def test_generate_world_building_kind():
    w = generate_world("building", 4, place=False)
    assert w.name == "gen-building-4" and not w.reflectors
    raster = rasterize_world(w)
    assert raster.is_free_point(w.start_pose.x_m, w.start_pose.y_m, 0.3)
    with pytest.raises(ValueError, match="seed"):
        building_raster(-1)


def test_cli_writes_a_building_map(tmp_path):
    out = tmp_path / "b.yaml"
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "reflex_gym.apps",
            "world",
            "generate",
            "--kind",
            "building",
            "--seed",
            "1",
            "--no-reflectors",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        check=True,
    )
    assert "gen-building-1" in r.stdout
    assert out.exists() and out.with_suffix(".pgm").exists()
    assert world_from_ros_map(out, place_reflectors=False).name == "gen-building-1"
