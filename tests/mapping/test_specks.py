"""The unseen specks the planners count as free (:func:`speck_cells`), and what they must not
take for one: the unseen tip of a wall band."""

import numpy as np

from reflex_gym.mapping.clearance import clearance_from_cells, fill_specks, speck_cells
from reflex_gym.mapping.occupancy import FREE, OCCUPIED, UNKNOWN

RES_M = 0.05


def _free_map(h: int = 20, w: int = 20) -> np.ndarray:
    cells = np.full((h, w), UNKNOWN, dtype=np.uint8)
    cells[2:-2, 2:-2] = FREE
    return cells


def test_a_single_unseen_cell_and_a_one_cell_streak_are_specks():
    cells = _free_map()
    cells[6, 6] = UNKNOWN  # a speck
    cells[10, 4:12] = UNKNOWN  # a streak between two beams' lines, one cell wide
    for k in range(5):
        cells[4 + k, 12 + k] = UNKNOWN  # a diagonal streak
    specks = speck_cells(cells)
    assert specks[6, 6]
    assert specks[10, 4:12].all()
    assert all(specks[4 + k, 12 + k] for k in range(5))
    # the border of the known square is no speck: the unknown outside is not between free
    assert not specks[1, :].any() and not specks[:, 1].any()
    filled = fill_specks(cells)
    assert (filled[specks] == FREE).all()
    assert (filled[~specks] == cells[~specks]).all()


def test_the_unseen_tip_of_a_wall_band_is_no_speck():
    """A wall two cells thick seen from above and below and past its end (a door's jamb):
    its face above is black, the band behind unseen, and past the end the floor is free on
    three sides. A 3 x 3 closing of the free cells (the rule before) filled the band's last
    cells, and the clearance there counted them as floor: the robot backed into the jamb
    (gen-building-910006, frontier agent)."""
    cells = _free_map(24, 30)
    cells[11:13, 2:16] = UNKNOWN  # the band, rows 11-12, ending at column 15
    cells[13, 2:14] = OCCUPIED  # the face seen from above, not up to the end
    specks = speck_cells(cells)
    assert not specks[11:13, 2:16].any()
    clearance = clearance_from_cells(cells, RES_M)
    # every cell of the band, its tip too, is not passable: clearance 0
    assert (clearance[11:13, 2:16] == 0.0).all()
    # the floor beside the tip keeps half a cell to it
    assert clearance[11, 16] == np.float32(0.5 * RES_M)
    # a wall band one cell thick is still a gap one cell wide past its face: the rule's limit
    thin = _free_map(24, 30)
    thin[11, 2:16] = UNKNOWN
    assert speck_cells(thin)[11, 15]


def test_occupied_cells_are_never_specks_and_do_not_make_one():
    cells = _free_map()
    cells[8, 8] = OCCUPIED
    cells[8, 9] = UNKNOWN
    specks = speck_cells(cells)
    assert not specks[8, 8]
    assert specks[8, 9]  # free above and below it
    cells[9, 9] = OCCUPIED  # now black above, and black to its left: no free pair
    assert not speck_cells(cells)[8, 9]
    # nor across a diagonal (free at its lower left and upper right)
    assert cells[7, 8] == FREE and cells[9, 10] == FREE
