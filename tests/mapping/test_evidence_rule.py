"""The evidence update rule (``OccupancyGrid(rule="evidence")``): exact beam traversal, the
hit taken 1 cm behind the measured range, passes ending half a cell before it, and occupied
cells that the beams crossing them clear."""

import math

import numpy as np
import pytest

from reflex_gym.geometry import Pose2D
from reflex_gym.mapping.occupancy import CLEAR_RATIO, FREE, OCCUPIED, OccupancyGrid
from reflex_gym.scan import S300_ANGLES_RAD
from reflex_gym.sim.s300 import SimulatedS300
from reflex_gym.world.model import World


def small_grid(**kw):
    """A 2 m grid of 10 cm cells from (0, 0), the evidence rule unless ``rule`` says."""
    return OccupancyGrid(20, 20, 0.1, origin_x_m=0.0, origin_y_m=0.0, **{"rule": "evidence", **kw})


def _one_beam(g: OccupancyGrid, range_m: float) -> None:
    """One beam along +x from (0.05, 0.05): the middle of cell (0, 0)."""
    g.update_ranges(np.array([range_m]), np.array([0.0]), Pose2D(0.05, 0.05, 0.0))


@pytest.mark.parametrize(
    "range_m, hit_cell, free_cells",
    [
        (0.43, 4, 4),  # ends at 0.48 m: its hit 1 cm further, in cell 4
        (0.44, 5, 5),  # ends at 0.49 m: the hit at 0.50 m; passes end at 0.44 m, in cell 4
        (0.50, 5, 5),  # ends at 0.55 m: passes to 0.50 m, the start of the hit's cell 5
    ],
)
def test_a_beam_marks_the_cell_1_cm_behind_its_end_and_frees_those_half_a_cell_before(
    range_m, hit_cell, free_cells
):
    g = small_grid()
    assert g.rule == "evidence" and g.hit_depth_m == pytest.approx(0.01)
    assert g.free_gap_m == pytest.approx(0.05)  # half of this grid's 0.1 m cells
    _one_beam(g, range_m)
    assert {tuple(c) for c in np.argwhere(g.cells == OCCUPIED)} == {(0, hit_cell)}
    assert {tuple(c) for c in np.argwhere(g.cells == FREE)} == {(0, i) for i in range(free_cells)}
    assert g.hit_counts[0, hit_cell] == 1 and g.pass_counts[0, hit_cell] == 0
    assert g.pass_counts[0, :free_cells].tolist() == [1] * free_cells


def test_the_cells_a_beam_crosses_are_exactly_those_its_segment_passes_through():
    # no-return beams clear their whole segment: compare with the cells of points every
    # 10 micrometres along it
    rng = np.random.default_rng(3)
    for _ in range(25):
        g = OccupancyGrid(200, 200, 0.05, rule="evidence")
        x, y = rng.uniform(-1.0, 1.0, 2)
        a = float(rng.uniform(-math.pi, math.pi))
        g.update_ranges(np.array([np.inf]), np.array([0.0]), Pose2D(x, y, a), max_range_m=3.0)
        t = np.arange(0.0, 3.0, 1e-5)
        iy, ix = g.frame.cells_of(np.column_stack([x + t * math.cos(a), y + t * math.sin(a)]))
        want = set(zip(iy.tolist(), ix.tolist(), strict=True))
        got = {tuple(c) for c in np.argwhere(g.cells == FREE)}
        assert got == want
        assert not (g.cells == OCCUPIED).any()


def test_a_stray_hit_in_free_space_is_cleared_by_the_beams_that_cross_it():
    g = small_grid()
    _one_beam(g, 0.27)  # a short echo: cell 3 (its end 0.32 m + 1 cm)
    assert g.cells[0, 3] == OCCUPIED
    # crossed by the beams to the wall at cell 8: kept while its passes are at most
    # CLEAR_RATIO x its one hit, cleared by the next
    for k in range(int(CLEAR_RATIO)):
        _one_beam(g, 0.77)
        assert g.cells[0, 3] == OCCUPIED, k
    _one_beam(g, 0.77)
    assert g.cells[0, 3] == FREE and g.cells[0, 8] == OCCUPIED
    # crossed 10 more times, one more stray echo does not mark it again (2 x 2 < 13 passes)
    for _ in range(10):
        _one_beam(g, 0.77)
    _one_beam(g, 0.27)
    assert g.cells[0, 3] == FREE


def test_a_wall_crossed_by_few_beams_stays_a_wall():
    g = small_grid()
    for _ in range(10):
        _one_beam(g, 0.77)  # the wall at cell 8
    _one_beam(g, 0.87)  # one echo from behind it, cell 9 (through a gap of the wall, say)
    assert g.cells[0, 8] == OCCUPIED and g.cells[0, 9] == OCCUPIED


def test_the_thesis_rule_is_there_for_the_thesiss_maps():
    g = small_grid(rule="thesis")
    assert g.hit_counts is None and g.hit_depth_m == 0.0
    _one_beam(g, 0.27)
    _one_beam(g, 0.77)
    assert g.cells[0, 3] == OCCUPIED  # sticky: never cleared
    with pytest.raises(ValueError, match="rule"):
        small_grid(rule="bayes")
    with pytest.raises(ValueError, match="hit_depth_m"):
        small_grid(rule="thesis", hit_depth_m=0.01)
    with pytest.raises(ValueError, match="clear_ratio"):
        small_grid(clear_ratio=float("nan"))


def _room() -> World:
    """A 6 m x 4 m room, its walls on 5 cm cell boundaries of a grid with origin (0, 0)."""
    ring = np.array([[0, 0], [6, 0], [6, 4], [0, 4], [0, 0]], float)
    return World("room", "a 6 m x 4 m room", (ring,), start_pose=Pose2D(3.0, 2.0, 0.0))


@pytest.mark.parametrize("rule", ["evidence", "thesis"])
def test_walls_seen_by_a_noisy_scanner_keep_their_thickness(rule):
    # the scanner's 1 cm range noise puts half the echoes of a wall lying on a cell boundary
    # into the free cell in front of it; the thesis's sticky rule keeps every one of them, and
    # the wall grows a cell into the room (every door narrowed by two); the evidence rule
    # clears them (the beams ending in the wall cross them)
    world = _room()
    s300 = SimulatedS300(world, seed=1)
    g = OccupancyGrid(200, 200, 0.05, origin_x_m=-2.0, origin_y_m=-2.0, rule=rule)
    rng = np.random.default_rng(0)
    for _ in range(30):
        pose = Pose2D(3.0 + rng.uniform(-1, 1), 1.5 + rng.uniform(-0.5, 0.5), rng.uniform(-3, 3))
        g.update_ranges(s300.scan_at(pose).ranges_m, S300_ANGLES_RAD, pose)
    wall_row = g.cell_of(3.0, 4.01)[0]  # the north wall's cells, from y = 4.00 m
    cols = slice(g.cell_of(1.0, 0.0)[1], g.cell_of(5.0, 0.0)[1])
    in_front = g.cells[wall_row - 1, cols]
    assert (g.cells[wall_row, cols] == OCCUPIED).all()  # closed
    if rule == "evidence":
        assert (in_front == FREE).all()
    else:
        assert (in_front == OCCUPIED).sum() > 10  # what the evidence rule fixes


@pytest.mark.parametrize("rule", ["evidence", "thesis"])
def test_a_wall_seen_only_at_grazing_angles_stays_closed(rule):
    # from 0.3 m off the south wall looking along it: the beams that end on its far part
    # run close by its face; none may open it (the thesis's lines, drawn from cell centre
    # to cell centre, cut through it), and the row in front of it stays free
    world = _room()
    s300 = SimulatedS300(world, seed=2)
    g = OccupancyGrid(200, 200, 0.05, origin_x_m=-2.0, origin_y_m=-2.0, rule=rule)
    for k in range(20):
        pose = Pose2D(0.5 + 0.02 * k, 0.3, 0.0)
        g.update_ranges(s300.scan_at(pose).ranges_m, S300_ANGLES_RAD, pose)
    wall_row = g.cell_of(3.0, -0.01)[0]  # the south wall's cells, below y = 0
    cols = slice(g.cell_of(0.5, 0.0)[1], g.cell_of(5.5, 0.0)[1])
    wall, in_front = g.cells[wall_row, cols], g.cells[wall_row + 1, cols]
    if rule == "evidence":
        assert FREE not in wall and (wall == OCCUPIED).mean() > 0.9  # the rest unseen
        assert (in_front == FREE).all()
    else:
        assert (wall == FREE).sum() > 10 and (in_front == OCCUPIED).mean() > 0.5


def test_the_env_and_its_flight_log_keep_the_map_rule(tmp_path):
    from reflex_gym.agents import NearestFrontierAgent
    from reflex_gym.apps.explore_job import run_exploration
    from reflex_gym.apps.flight_recorder import FlightRecorder, replay
    from reflex_gym.envs.explore import ExploreEnv

    assert ExploreEnv("thesis-room", fidelity="fast").map_rule == "thesis"  # the default
    with pytest.raises(ValueError, match="map_rule"):
        ExploreEnv("thesis-room", map_rule="bayes")
    env = ExploreEnv("thesis-room", fidelity="fast", map_rule="evidence", render_mode="rgb_array")
    log = tmp_path / "run.mcap"
    with FlightRecorder(log) as rec:
        run_exploration(env, NearestFrontierAgent(), None, seed=0, max_steps=2, recorder=rec)
    assert env.system.grid.rule == "evidence" and env.system.grid.hit_counts.sum() > 0
    result = replay(log)
    assert result.grid.rule == "evidence"
    np.testing.assert_array_equal(result.grid.cells, env.system.grid.cells)
