"""The thesis's three-state occupancy grid map (thesis 3.5.1).

Cells hold one of three ``uint8`` values, the thesis's colours in grey levels: ``OCCUPIED = 0``
(black, obstacle), ``UNKNOWN = 128`` (grey, unsearched), ``FREE = 255`` (white, searched).
The default map is 800 x 800 cells of 5 cm (40 m x 40 m) with the map frame's origin, the
sensor pose of the first scan (SPEC.md section 2), at its centre.

Indexing: ``cells[iy, ix]``, rows growing with y (map frame x right, y up on screen). Cell
``(iy, ix)`` covers ``[origin_x + ix*res, origin_x + (ix+1)*res)`` in x, likewise in y.
Images (PNG, PGM) are written top row first, i.e. flipped, as ROS map_server expects.

Update rule, per scan, from the sensor pose in the map frame (eqs. 3.11-3.13): every beam's
hit point is transformed to the map frame; the cells of the Bresenham line from the sensor
cell to the hit cell, hit cell excluded, become FREE; then every hit cell becomes OCCUPIED
(so within one scan a neighbouring beam's free line never erases a hit). A beam with no
return (``inf`` or beyond ``max_range_m``) clears its whole line up to ``max_range_m`` and
marks nothing. With ``sticky_occupied=True`` (default) a FREE write never clears an OCCUPIED
cell from an earlier scan: the world is static, and grazing beams would otherwise punch holes
in walls that the occupied map check (85 % black along the boundary) needs closed.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import cv2
import numba
import numpy as np
import yaml

from .geometry import Pose2D
from .raster import GroundTruthRaster
from .scan import S300_ANGLES_RAD, S300_MAX_RANGE_M, Scan

__all__ = [
    "FREE",
    "OCCUPIED",
    "UNKNOWN",
    "CoverageEvaluator",
    "CoverageReport",
    "MapFormatError",
    "OccupancyGrid",
    "bresenham_cells",
    "known_window",
]

OCCUPIED = np.uint8(0)
UNKNOWN = np.uint8(128)
FREE = np.uint8(255)

# ROS map_server trinary values for PGM files (negate: 0)
_PGM_FREE = 254
_PGM_OCCUPIED = 0
_PGM_UNKNOWN = 205


# what a FREE write turns each cell value into
_LUT_STICKY = np.full(256, 255, dtype=np.uint8)
_LUT_STICKY[0] = 0
_LUT_OVERWRITE = np.full(256, 255, dtype=np.uint8)
_S300_COS = np.cos(S300_ANGLES_RAD)
_S300_SIN = np.sin(S300_ANGLES_RAD)


def _beam_directions(angles_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    if angles_rad is S300_ANGLES_RAD:
        return _S300_COS, _S300_SIN
    a = np.ascontiguousarray(angles_rad, dtype=np.float64)
    return np.cos(a), np.sin(a)


class MapFormatError(ValueError):
    """A map file (PNG, PGM or map_server YAML) was refused; the message names it."""


@numba.njit(cache=True, nogil=True, inline="always")
def _line_free(
    cells: np.ndarray, lut: np.ndarray, x0: int, y0: int, x1: int, y1: int, include_end: bool
) -> None:
    """Bresenham from (x0, y0) to (x1, y1), major axis stepping; cells become lut[cell]."""
    h, w = cells.shape
    dx = abs(x1 - x0)
    dy = abs(y1 - y0)
    sx = 1 if x1 >= x0 else -1
    sy = 1 if y1 >= y0 else -1
    n = max(dx, dy) + (1 if include_end else 0)
    inside = 0 <= x0 < w and 0 <= y0 < h and 0 <= x1 < w and 0 <= y1 < h
    x = x0
    y = y0
    if dx >= dy:
        err = 2 * dy - dx
        for _ in range(n):
            if inside or (0 <= x < w and 0 <= y < h):
                cells[y, x] = lut[cells[y, x]]
            if err > 0:
                y += sy
                err -= 2 * dx
            err += 2 * dy
            x += sx
    else:
        err = 2 * dx - dy
        for _ in range(n):
            if inside or (0 <= x < w and 0 <= y < h):
                cells[y, x] = lut[cells[y, x]]
            if err > 0:
                x += sx
                err -= 2 * dy
            err += 2 * dx
            y += sy


@numba.njit(cache=True, nogil=True)
def _update_kernel(
    cells: np.ndarray,
    ranges: np.ndarray,
    cos_a: np.ndarray,
    sin_a: np.ndarray,
    sx: float,
    sy: float,
    heading: float,
    max_range: float,
    origin_x: float,
    origin_y: float,
    res: float,
    lut: np.ndarray,
    hit_ix: np.ndarray,
    hit_iy: np.ndarray,
) -> int:
    h, w = cells.shape
    inv = 1.0 / res
    c0 = int(math.floor((sx - origin_x) * inv))
    r0 = int(math.floor((sy - origin_y) * inv))
    ch = math.cos(heading)
    sh = math.sin(heading)
    n_hits = 0
    for k in range(ranges.shape[0]):
        r = ranges[k]
        hit = r <= max_range  # False for inf and NaN
        if not hit:
            r = max_range
        dx = ch * cos_a[k] - sh * sin_a[k]
        dy = sh * cos_a[k] + ch * sin_a[k]
        c1 = int(math.floor((sx + r * dx - origin_x) * inv))
        r1 = int(math.floor((sy + r * dy - origin_y) * inv))
        _line_free(cells, lut, c0, r0, c1, r1, not hit)
        if hit:
            hit_ix[n_hits] = c1
            hit_iy[n_hits] = r1
            n_hits += 1
    for i in range(n_hits):
        if 0 <= hit_ix[i] < w and 0 <= hit_iy[i] < h:
            cells[hit_iy[i], hit_ix[i]] = 0
    return n_hits


def bresenham_cells(x0: int, y0: int, x1: int, y1: int) -> list[tuple[int, int]]:
    """Reference (pure Python) Bresenham line from ``(x0, y0)`` to ``(x1, y1)`` inclusive.

    Steps along the major axis; the minor coordinate steps when the error term is positive
    (the map update uses the same rule, so both yield the same cells).
    """
    dx, dy = abs(x1 - x0), abs(y1 - y0)
    sx, sy = (1 if x1 >= x0 else -1), (1 if y1 >= y0 else -1)
    out = []
    x, y = x0, y0
    if dx >= dy:
        err = 2 * dy - dx
        for _ in range(dx + 1):
            out.append((x, y))
            if err > 0:
                y += sy
                err -= 2 * dx
            err += 2 * dy
            x += sx
    else:
        err = 2 * dx - dy
        for _ in range(dy + 1):
            out.append((x, y))
            if err > 0:
                x += sx
                err -= 2 * dy
            err += 2 * dx
            y += sy
    return out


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
        self.geometry = (like.shape, like.resolution_m, like.origin_x_m, like.origin_y_m)
        h, w = truth.shape
        iy, ix = np.mgrid[0:h, 0:w]
        map_xy = map_pose_in_world.inverse().transform_points(
            truth.cell_centres_xy(iy.ravel(), ix.ravel())
        )
        mc = np.floor((map_xy[:, 0] - like.origin_x_m) / like.resolution_m).astype(np.int64)
        mr = np.floor((map_xy[:, 1] - like.origin_y_m) / like.resolution_m).astype(np.int64)
        inside = (mc >= 0) & (mc < like.shape[1]) & (mr >= 0) & (mr < like.shape[0])
        self._inside = inside
        self._flat = (mr * like.shape[1] + mc)[inside]
        kernel = np.ones((3, 3), np.uint8)
        self._occ_truth_dil = cv2.dilate(truth.occupied.astype(np.uint8), kernel) > 0
        self._free_truth = truth.free_connected
        self._boundary = truth.boundary_occupied

    def __call__(self, grid: OccupancyGrid) -> CoverageReport:
        """The :class:`CoverageReport` of ``grid``."""
        if (grid.shape, grid.resolution_m, grid.origin_x_m, grid.origin_y_m) != self.geometry:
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
            mxy = np.column_stack(
                [
                    grid.origin_x_m + (occ_c + 0.5) * grid.resolution_m,
                    grid.origin_y_m + (occ_r + 0.5) * grid.resolution_m,
                ]
            )
            wxy = self.map_pose_in_world.transform_points(mxy)
            ty = np.floor((wxy[:, 1] - truth.origin_y_m) / truth.resolution_m).astype(np.int64)
            tx = np.floor((wxy[:, 0] - truth.origin_x_m) / truth.resolution_m).astype(np.int64)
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


def known_window(cells: np.ndarray, margin_cells: int = 20) -> tuple[slice, slice]:
    """``(rows, cols)`` slices around every known (non-UNKNOWN) cell of a (H, W) map in the
    three values, plus a margin; the whole array when nothing is known."""
    known = cells != UNKNOWN
    rows_any = np.flatnonzero(known.any(axis=1))
    if len(rows_any) == 0:
        return slice(0, cells.shape[0]), slice(0, cells.shape[1])
    cols_any = np.flatnonzero(known[rows_any[0] : rows_any[-1] + 1].any(axis=0))
    r0, r1, c0, c1 = rows_any[0], rows_any[-1], cols_any[0], cols_any[-1]
    return (
        slice(max(0, r0 - margin_cells), min(cells.shape[0], r1 + margin_cells + 1)),
        slice(max(0, c0 - margin_cells), min(cells.shape[1], c1 + margin_cells + 1)),
    )


@numba.njit(cache=True, nogil=True)
def _mark_rect_kernel(cells, ox, oy, res, cx, cy, c, s, hl, hw):
    """UNKNOWN -> FREE for cell centres in the rotated rectangle; the number changed."""
    h, w = cells.shape
    ex = abs(c) * hl + abs(s) * hw  # half extents of the bounding box
    ey = abs(s) * hl + abs(c) * hw
    c0 = max(int(math.floor((cx - ex - ox) / res)), 0)
    c1 = min(int(math.ceil((cx + ex - ox) / res)), w - 1)
    r0 = max(int(math.floor((cy - ey - oy) / res)), 0)
    r1 = min(int(math.ceil((cy + ey - oy) / res)), h - 1)
    n = 0
    for iy in range(r0, r1 + 1):
        py = oy + (iy + 0.5) * res - cy
        for ix in range(c0, c1 + 1):
            if cells[iy, ix] != UNKNOWN:
                continue
            px = ox + (ix + 0.5) * res - cx
            if abs(c * px + s * py) <= hl and abs(-s * px + c * py) <= hw:
                cells[iy, ix] = FREE
                n += 1
    return n


class OccupancyGrid:
    """A three-state occupancy grid in the map frame.

    Args:
        width_cells, height_cells: size in cells (default 800 x 800).
        resolution_m: cell size in metres (default 0.05).
        origin_x_m, origin_y_m: map-frame coordinates of the lower-left corner of cell (0, 0);
            default: the map frame's origin at the centre of the grid.
        sticky_occupied: see the module docstring.
    """

    def __init__(
        self,
        width_cells: int = 800,
        height_cells: int = 800,
        resolution_m: float = 0.05,
        origin_x_m: float | None = None,
        origin_y_m: float | None = None,
        sticky_occupied: bool = True,
    ) -> None:
        if width_cells < 1 or height_cells < 1:
            raise ValueError("width_cells and height_cells must be >= 1")
        if not (resolution_m > 0 and math.isfinite(resolution_m)):
            raise ValueError(f"resolution_m must be > 0, got {resolution_m}")
        self.resolution_m = float(resolution_m)
        self.origin_x_m = (
            -width_cells * resolution_m / 2 if origin_x_m is None else float(origin_x_m)
        )
        self.origin_y_m = (
            -height_cells * resolution_m / 2 if origin_y_m is None else float(origin_y_m)
        )
        self.sticky_occupied = sticky_occupied
        self.cells = np.full((height_cells, width_cells), UNKNOWN, dtype=np.uint8)
        #: incremented by every update through this class (for caching what depends on the map)
        self.version = 0
        self._hit_ix = np.empty(len(S300_ANGLES_RAD), dtype=np.int64)
        self._hit_iy = np.empty(len(S300_ANGLES_RAD), dtype=np.int64)

    # -- geometry --------------------------------------------------------------------------
    @property
    def shape(self) -> tuple[int, int]:
        """``(height_cells, width_cells)``."""
        return self.cells.shape  # type: ignore[return-value]

    def cell_of(self, x_m: float, y_m: float) -> tuple[int, int]:
        """``(iy, ix)`` of the cell holding map-frame point ``(x_m, y_m)``."""
        return (
            int(math.floor((y_m - self.origin_y_m) / self.resolution_m)),
            int(math.floor((x_m - self.origin_x_m) / self.resolution_m)),
        )

    def cell_centre(self, iy: int, ix: int) -> tuple[float, float]:
        """Map-frame ``(x_m, y_m)`` of the centre of cell ``(iy, ix)``."""
        return (
            self.origin_x_m + (ix + 0.5) * self.resolution_m,
            self.origin_y_m + (iy + 0.5) * self.resolution_m,
        )

    # -- update ----------------------------------------------------------------------------
    def update(
        self, scan: Scan, sensor_pose: Pose2D, max_range_m: float = S300_MAX_RANGE_M
    ) -> None:
        """Integrate one scan taken at ``sensor_pose`` (map frame)."""
        self.update_ranges(scan.ranges_m, scan.angles_rad, sensor_pose, max_range_m)

    def update_ranges(
        self,
        ranges_m: np.ndarray,
        angles_rad: np.ndarray,
        sensor_pose: Pose2D,
        max_range_m: float = S300_MAX_RANGE_M,
    ) -> None:
        """Integrate beams given as ranges (m, ``inf`` = no return) at sensor-frame angles."""
        ranges = np.ascontiguousarray(ranges_m, dtype=np.float64)
        if ranges.ndim != 1 or np.shape(angles_rad) != ranges.shape:
            raise ValueError("ranges_m and angles_rad must be 1-D arrays of one length")
        x, y, th = float(sensor_pose.x_m), float(sensor_pose.y_m), float(sensor_pose.heading_rad)
        if not (math.isfinite(x) and math.isfinite(y) and math.isfinite(th)):
            raise ValueError(f"sensor pose must be finite, got {sensor_pose}")
        cos_a, sin_a = _beam_directions(angles_rad)
        if len(ranges) > len(self._hit_ix):
            self._hit_ix = np.empty(len(ranges), dtype=np.int64)
            self._hit_iy = np.empty(len(ranges), dtype=np.int64)
        self.version += 1
        _update_kernel(
            self.cells,
            ranges,
            cos_a,
            sin_a,
            x,
            y,
            th,
            float(max_range_m),
            self.origin_x_m,
            self.origin_y_m,
            self.resolution_m,
            _LUT_STICKY if self.sticky_occupied else _LUT_OVERWRITE,
            self._hit_ix,
            self._hit_iy,
        )

    def mark_free_rectangle(
        self, x_m: float, y_m: float, heading_rad: float, length_m: float, width_m: float
    ) -> int:
        """Mark the UNKNOWN cells whose centres lie inside a rectangle (centre ``x_m, y_m`` and
        ``heading_rad`` in the map frame, ``length_m`` along the heading, ``width_m`` across)
        as FREE; OCCUPIED cells are kept. Used for the robot's own footprint: where the robot
        stands is free, although its scanner cannot see behind itself. Returns cells changed."""
        vals = (x_m, y_m, heading_rad, length_m, width_m)
        if not all(math.isfinite(v) for v in vals) or length_m < 0 or width_m < 0:
            raise ValueError(f"rectangle must be finite with sizes >= 0, got {vals}")
        n = int(
            _mark_rect_kernel(
                self.cells,
                self.origin_x_m,
                self.origin_y_m,
                self.resolution_m,
                x_m,
                y_m,
                math.cos(heading_rad),
                math.sin(heading_rad),
                length_m / 2.0,
                width_m / 2.0,
            )
        )
        if n:
            self.version += 1
        return n

    # -- statistics ------------------------------------------------------------------------
    def counts(self) -> dict[str, int]:
        """Number of cells per state."""
        return {
            "occupied": int((self.cells == OCCUPIED).sum()),
            "free": int((self.cells == FREE).sum()),
            "unknown": int((self.cells == UNKNOWN).sum()),
        }

    def copy(self) -> OccupancyGrid:
        """An independent copy."""
        other = OccupancyGrid.__new__(OccupancyGrid)
        other.__dict__.update(self.__dict__)
        other.cells = self.cells.copy()
        other._hit_ix = self._hit_ix.copy()
        other._hit_iy = self._hit_iy.copy()
        return other

    def coverage(self, truth: GroundTruthRaster, map_pose_in_world: Pose2D) -> CoverageReport:
        """Compare with ground truth; ``map_pose_in_world`` is the map frame in the world frame.

        Each ground-truth cell centre is transformed into the map frame and looked up
        (nearest cell); cells falling outside the map count as unknown. For repeated
        comparisons in one episode use a :class:`CoverageEvaluator`.
        """
        return CoverageEvaluator(truth, map_pose_in_world, self)(self)

    # -- files -----------------------------------------------------------------------------
    def to_image(self) -> np.ndarray:
        """(H, W) uint8 grey image, top row = largest y (the thesis's colours)."""
        return np.ascontiguousarray(self.cells[::-1])

    def known_window(self, margin_cells: int = 20) -> tuple[slice, slice]:
        """``(rows, cols)`` slices around every known (non-UNKNOWN) cell, plus a margin."""
        return known_window(self.cells, margin_cells)

    def save_preview_png(self, path: str | Path, scale: int = 2, margin_cells: int = 20) -> Path:
        """Write the known part of the map, enlarged ``scale`` times (for looking at it)."""
        rows, cols = self.known_window(margin_cells)
        crop = self.cells[rows, cols][::-1]
        img = np.repeat(np.repeat(crop, scale, axis=0), scale, axis=1)
        path = Path(path)
        if not cv2.imwrite(str(path), img):
            raise MapFormatError(f"{path}: could not write PNG")
        return path

    def save_png(self, path: str | Path) -> Path:
        """Write the map as an 8-bit grey PNG (black / grey / white)."""
        path = Path(path)
        if not cv2.imwrite(str(path), self.to_image()):
            raise MapFormatError(f"{path}: could not write PNG")
        return path

    @classmethod
    def from_image(
        cls,
        image: np.ndarray,
        resolution_m: float = 0.05,
        origin_x_m: float | None = None,
        origin_y_m: float | None = None,
        source: str = "<image>",
    ) -> OccupancyGrid:
        """Build a map from a grey image in the thesis's colours (0 / 128 / 255 only)."""
        img = np.asarray(image)
        if img.ndim != 2 or img.dtype != np.uint8:
            raise MapFormatError(
                f"{source}: expected an 8-bit single-channel image, got "
                f"{img.dtype} with shape {img.shape}"
            )
        bad = ~np.isin(img, (OCCUPIED, UNKNOWN, FREE))
        if bad.any():
            r, c = np.argwhere(bad)[0]
            raise MapFormatError(
                f"{source}: pixel (row {r}, column {c}) has value {img[r, c]}, "
                "expected 0, 128 or 255"
            )
        grid = cls(img.shape[1], img.shape[0], resolution_m, origin_x_m, origin_y_m)
        grid.cells[:] = img[::-1]
        return grid

    @classmethod
    def load_png(cls, path: str | Path, resolution_m: float = 0.05) -> OccupancyGrid:
        """Read a map PNG written by :meth:`save_png` (origin: centre of the image)."""
        path = Path(path)
        img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
        if img is None:
            raise MapFormatError(f"{path}: not a readable image")
        return cls.from_image(img, resolution_m, source=str(path))

    def save_ros(self, path_stem: str | Path) -> tuple[Path, Path]:
        """Write ROS map_server files ``STEM.pgm`` (binary P5) and ``STEM.yaml``.

        Trinary encoding with ``negate: 0``: free 254, occupied 0, unknown 205; thresholds
        0.65 / 0.196 classify them back exactly. ``origin`` is the lower-left cell corner.
        """
        stem = Path(path_stem)
        pgm, yml = stem.with_suffix(".pgm"), stem.with_suffix(".yaml")
        img = np.full(self.shape, _PGM_UNKNOWN, dtype=np.uint8)
        img[self.cells == FREE] = _PGM_FREE
        img[self.cells == OCCUPIED] = _PGM_OCCUPIED
        img = img[::-1]
        header = f"P5\n# reflex-gym occupancy grid, {self.resolution_m} m/cell\n{img.shape[1]} {img.shape[0]}\n255\n"
        pgm.write_bytes(header.encode("ascii") + img.tobytes())
        meta = {
            "image": pgm.name,
            "mode": "trinary",
            "resolution": self.resolution_m,
            "origin": [self.origin_x_m, self.origin_y_m, 0.0],
            "negate": 0,
            "occupied_thresh": 0.65,
            "free_thresh": 0.196,
        }
        yml.write_text(yaml.safe_dump(meta, sort_keys=False), encoding="utf-8")
        return pgm, yml

    @classmethod
    def load_ros(cls, yaml_path: str | Path) -> OccupancyGrid:
        """Read a ROS map_server map (``.yaml`` + image) into three states.

        Applies map_server's rule: ``p = (255 - v) / 255`` (or ``v / 255`` with ``negate``);
        ``p > occupied_thresh`` -> OCCUPIED, ``p < free_thresh`` -> FREE, else UNKNOWN.
        The map's origin yaw must be 0 (rotated maps are refused).
        """
        from .rosmap import read_map_server_yaml

        meta = read_map_server_yaml(yaml_path)
        grid = cls(
            meta.occupied.shape[1],
            meta.occupied.shape[0],
            meta.resolution_m,
            meta.origin_x_m,
            meta.origin_y_m,
        )
        grid.cells[:] = UNKNOWN
        grid.cells[meta.free] = FREE
        grid.cells[meta.occupied] = OCCUPIED
        return grid
