"""The segment grid answers line-of-sight and distance queries exactly as the brute force."""

import numpy as np
import pytest

from reflex_gym.world.building import generate_building
from reflex_gym.world.raycast import segments_block
from reflex_gym.world.segment_index import SegmentGrid


@pytest.fixture(scope="module")
def floor():
    return generate_building(1)


def _queries(world, n=6000, seed=0):
    rng = np.random.default_rng(seed)
    x0, y0, x1, y1 = world.bounds
    a = np.column_stack([rng.uniform(x0 - 1, x1 + 1, n), rng.uniform(y0 - 1, y1 + 1, n)])
    b = a + rng.normal(0.0, 5.0, (n, 2))
    k = n // 4
    # on the pixel lattice, along the axes and the diagonals, through cell corners
    a[:k] = np.round(a[:k] / 0.05) * 0.05
    b[:k] = a[:k] + np.array([3.0, 0.0])
    a[k : 2 * k] = np.round(a[k : 2 * k] / 0.05) * 0.05
    b[k : 2 * k] = a[k : 2 * k] + np.array([0.0, -2.5])
    a[2 * k : 3 * k] = np.round(a[2 * k : 3 * k] / 0.5) * 0.5
    b[2 * k : 3 * k] = a[2 * k : 3 * k] + np.array([2.0, 2.0])
    return a, b


@pytest.mark.parametrize("cell_m", [0.05, 0.37, 0.5, 2.0, 100.0])
def test_line_of_sight_matches_the_brute_force(floor, cell_m):
    grid = SegmentGrid.build(floor.segments, cell_m)
    a, b = _queries(floor)
    expected = segments_block(a, b, floor.segments)
    assert 0.2 < expected.mean() < 0.95  # both answers occur
    assert np.array_equal(grid.blocks(a, b), expected)
    assert np.array_equal(grid.blocks(b, a), segments_block(b, a, floor.segments))


def test_near_matches_the_brute_force(floor):
    grid = SegmentGrid.build(floor.segments, 0.5)
    a, _ = _queries(floor, 3000, seed=1)
    seg = floor.segments
    p = a[:, None, :]
    s0, s1 = seg[None, :, :2], seg[None, :, 2:]
    d = s1 - s0
    t = np.clip(((p - s0) * d).sum(-1) / np.maximum((d * d).sum(-1), 1e-12), 0, 1)
    dist = np.linalg.norm(p - (s0 + t[..., None] * d), axis=-1).min(axis=1)
    for r in (0.02, 0.07, 0.6):
        assert np.array_equal(grid.near(a, r), dist < r)


def test_empty_and_bad_input():
    grid = SegmentGrid.build(np.zeros((0, 4)))
    assert not grid.blocks(np.zeros((2, 2)), np.ones((2, 2))).any()
    with pytest.raises(ValueError, match="cell_m"):
        SegmentGrid.build(np.zeros((0, 4)), 0.0)
    with pytest.raises(ValueError, match="same shape"):
        grid.blocks(np.zeros((2, 2)), np.zeros((3, 2)))
