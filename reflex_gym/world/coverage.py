"""How a map compares with a world's ground truth: coverage, occupied precision and recall.

The map (an :class:`~reflex_gym.mapping.occupancy.OccupancyGrid` in the map frame) and the
truth (a :class:`~reflex_gym.world.raster.GroundTruthRaster` in the world frame) are related
by the map frame's pose in the world (the first sensor pose). Each ground-truth cell centre is
transformed into the map frame and looked up (nearest cell); cells outside the map count as
unknown. Evaluation only: agents and the robot system never see it.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from reflex_gym.geometry import Pose2D
from reflex_gym.mapping.occupancy import FREE, OCCUPIED, UNKNOWN, OccupancyGrid
from reflex_gym.world.raster import GroundTruthRaster

__all__ = ["CoverageEvaluator", "CoverageReport", "coverage_report"]


@dataclass(frozen=True)
class CoverageReport:
    """How a map compares with a world's ground truth.

    Attributes:
        searched_fraction: share of the reachable free area (free cells connected to the
            start) that the map shows as seen: FREE, or OCCUPIED (a wall's edge drawn into
            the free cell beside it, or a reflector's post).
        occupied_precision: share of the map's OCCUPIED cells within one cell of a true
            wall or obstacle cell.
        occupied_recall: share of the true boundary cells (occupied cells next to the
            reachable free area) within one cell of an OCCUPIED map cell.
        free_area_m2, searched_area_m2: the two areas behind ``searched_fraction``.
        false_free_fraction: share of the map's FREE cells that lie on true occupied cells.
    """

    searched_fraction: float
    occupied_precision: float
    occupied_recall: float
    free_area_m2: float
    searched_area_m2: float
    false_free_fraction: float


class CoverageEvaluator:
    """Compares maps of one geometry with one ground truth; the cell lookup is computed once.

    Args:
        truth: the world's ground-truth raster.
        map_pose_in_world: the map frame in the world frame (the first sensor pose).
        like: a grid with the geometry (size, resolution, origin) of the maps to evaluate.
    """

    def __init__(
        self, truth: GroundTruthRaster, map_pose_in_world: Pose2D, like: OccupancyGrid
    ) -> None:
        self.truth = truth
        self.map_pose_in_world = map_pose_in_world
        self.geometry = like.frame
        h, w = truth.shape
        iy, ix = np.mgrid[0:h, 0:w]
        map_xy = map_pose_in_world.inverse().transform_points(
            truth.cell_centres_xy(iy.ravel(), ix.ravel())
        )
        mr, mc = like.frame.cells_of(map_xy)
        inside = (mc >= 0) & (mc < like.shape[1]) & (mr >= 0) & (mr < like.shape[0])
        self._inside = inside
        self._flat = (mr * like.shape[1] + mc)[inside]
        kernel = np.ones((3, 3), np.uint8)
        self._occ_truth_dil = cv2.dilate(truth.occupied.astype(np.uint8), kernel) > 0
        self._free_truth = truth.free_connected
        self._boundary = truth.boundary_occupied

    def __call__(self, grid: OccupancyGrid) -> CoverageReport:
        """The :class:`CoverageReport` of ``grid``."""
        if grid.frame != self.geometry:
            raise ValueError("the grid's geometry differs from the evaluator's")
        truth = self.truth
        h, w = truth.shape
        sampled = np.full(h * w, UNKNOWN, dtype=np.uint8)
        sampled[self._inside] = grid.cells.ravel()[self._flat]
        sampled = sampled.reshape(h, w)
        free_truth = self._free_truth
        # searched = seen: white, or black where a wall's edge falls into a true-free cell
        # (a wall is drawn in whichever cell its hit lands, so a row of free cells along
        # every wall reads black; counting only white would cap coverage near 98 %)
        searched = (sampled != UNKNOWN) & free_truth
        free_cells = int(free_truth.sum())
        map_occ_dil = (
            cv2.dilate((sampled == OCCUPIED).astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
        )
        # precision over the map's own occupied cells (not the resampled ones)
        rows, cols = grid.known_window(margin_cells=0)
        occ_r, occ_c = np.nonzero(grid.cells[rows, cols] == OCCUPIED)
        occ_r, occ_c = occ_r + rows.start, occ_c + cols.start
        if len(occ_r):
            mxy = np.column_stack(grid.frame.centre_of(occ_r, occ_c))
            wxy = self.map_pose_in_world.transform_points(mxy)
            ty, tx = truth.frame.cells_of(wxy)
            ok = (tx >= 0) & (tx < w) & (ty >= 0) & (ty < h)
            good = np.zeros(len(ty), dtype=bool)
            good[ok] = self._occ_truth_dil[ty[ok], tx[ok]]
            precision = float(good.mean())
        else:
            precision = 1.0
        n_boundary = int(self._boundary.sum())
        recall = float((self._boundary & map_occ_dil).sum() / n_boundary) if n_boundary else 1.0
        map_free = sampled == FREE
        n_map_free = int(map_free.sum())
        false_free = float((map_free & truth.occupied).sum() / n_map_free) if n_map_free else 0.0
        area = truth.resolution_m**2
        return CoverageReport(
            searched_fraction=float(searched.sum() / free_cells) if free_cells else 0.0,
            occupied_precision=precision,
            occupied_recall=recall,
            free_area_m2=free_cells * area,
            searched_area_m2=float(searched.sum()) * area,
            false_free_fraction=false_free,
        )


def coverage_report(
    grid: OccupancyGrid, truth: GroundTruthRaster, map_pose_in_world: Pose2D
) -> CoverageReport:
    """Compare ``grid`` with ``truth`` once (module docstring); for repeated comparisons in
    one episode use a :class:`CoverageEvaluator`, which computes the cell lookup once."""
    return CoverageEvaluator(truth, map_pose_in_world, grid)(grid)
