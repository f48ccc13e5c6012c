"""Map files, read and written in one place: PNG in the thesis's colours, and ROS map_server
maps (``.yaml`` + ``.pgm``/``.png``).

* PNG (:func:`save_png`, :func:`load_png`, :func:`grid_from_image`): an 8-bit grey image in
  the thesis's three values, 0 obstacle (black), 128 unsearched (grey), 255 searched
  (white), top row = the largest y; the map frame's origin at the image's centre.
* map_server (:func:`save_map_server`, :func:`load_map_server`,
  :func:`read_map_server_yaml`, :func:`read_pgm`): the YAML keys ``image``, ``resolution``,
  ``origin`` ``[x, y, yaw]`` (any yaw for a world, :mod:`reflex_gym.world.rosmap`; only 0
  for an occupancy grid), ``negate``, ``occupied_thresh``, ``free_thresh`` (``mode``
  trinary/scale is accepted; both read as three states here). A pixel's occupancy
  probability is ``p = (255 - v) / 255`` (``v / 255`` with ``negate: 1``);
  ``p > occupied_thresh`` is occupied, ``p < free_thresh`` free, anything between unknown.
  Written maps use the trinary values 254 free, 0 occupied, 205 unknown with ``negate: 0``
  and thresholds 0.65 / 0.196, which read back exactly.

Images are stored top row first, as map_server expects; in memory rows grow with y. A file
that cannot be used raises :class:`MapFormatError` naming the file and the key, line, pixel or
byte offset.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import yaml

from reflex_gym.geometry import GridFrame
from reflex_gym.mapping.occupancy import FREE, OCCUPIED, UNKNOWN, OccupancyGrid
from reflex_gym.yaml_lines import LineDict, YamlError, load_yaml_with_lines

__all__ = [
    "MapFormatError",
    "MapServerMap",
    "grid_from_image",
    "load_map_server",
    "load_png",
    "read_map_server_yaml",
    "read_pgm",
    "save_map_server",
    "save_png",
    "save_preview_png",
]

# ROS map_server trinary values for PGM files (negate: 0)
_PGM_FREE = 254
_PGM_OCCUPIED = 0
_PGM_UNKNOWN = 205


class MapFormatError(ValueError):
    """A map file (PNG, PGM or map_server YAML) was refused; the message names it and where."""


# -- PNG -------------------------------------------------------------------------------------
def save_png(grid: OccupancyGrid, path: str | Path) -> Path:
    """Write the whole map as an 8-bit grey PNG (black / grey / white)."""
    path = Path(path)
    if not cv2.imwrite(str(path), grid.to_image()):
        raise MapFormatError(f"{path}: could not write PNG")
    return path


def save_preview_png(
    grid: OccupancyGrid, path: str | Path, scale: int = 2, margin_cells: int = 20
) -> Path:
    """Write the known part of the map, enlarged ``scale`` times (for looking at it)."""
    rows, cols = grid.known_window(margin_cells)
    crop = grid.cells[rows, cols][::-1]
    img = np.repeat(np.repeat(crop, scale, axis=0), scale, axis=1)
    path = Path(path)
    if not cv2.imwrite(str(path), img):
        raise MapFormatError(f"{path}: could not write PNG")
    return path


def grid_from_image(
    image: np.ndarray,
    resolution_m: float = 0.05,
    origin_x_m: float | None = None,
    origin_y_m: float | None = None,
    source: str = "<image>",
) -> OccupancyGrid:
    """A map from a grey image in the thesis's colours (0 / 128 / 255 only), top row first."""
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
            f"{source}: pixel (row {r}, column {c}) has value {img[r, c]}, expected 0, 128 or 255"
        )
    grid = OccupancyGrid(img.shape[1], img.shape[0], resolution_m, origin_x_m, origin_y_m)
    grid.cells[:] = img[::-1]
    return grid


def load_png(path: str | Path, resolution_m: float = 0.05) -> OccupancyGrid:
    """Read a map PNG written by :func:`save_png` (the map frame at the image's centre)."""
    path = Path(path)
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None:
        raise MapFormatError(f"{path}: not a readable image")
    return grid_from_image(img, resolution_m, source=str(path))


# -- ROS map_server ------------------------------------------------------------------------------
def save_map_server(
    grid: OccupancyGrid, path_stem: str | Path, extra: dict | None = None
) -> tuple[Path, Path]:
    """Write ``STEM.pgm`` (binary P5) and ``STEM.yaml`` for map_server (module docstring);
    ``origin`` is the lower-left cell corner. ``extra`` goes into the YAML as the ``reflex:``
    mapping (name, start, reflectors: :mod:`reflex_gym.world.rosmap`)."""
    stem = Path(path_stem)
    pgm, yml = stem.with_suffix(".pgm"), stem.with_suffix(".yaml")
    img = np.full(grid.shape, _PGM_UNKNOWN, dtype=np.uint8)
    img[grid.cells == FREE] = _PGM_FREE
    img[grid.cells == OCCUPIED] = _PGM_OCCUPIED
    img = img[::-1]
    header = f"P5\n# reflex-gym occupancy grid, {grid.resolution_m} m/cell\n{img.shape[1]} {img.shape[0]}\n255\n"
    pgm.write_bytes(header.encode("ascii") + img.tobytes())
    meta = {
        "image": pgm.name,
        "mode": "trinary",
        "resolution": grid.resolution_m,
        "origin": [grid.origin_x_m, grid.origin_y_m, 0.0],
        "negate": 0,
        "occupied_thresh": 0.65,
        "free_thresh": 0.196,
    }
    if extra:
        meta["reflex"] = extra
    yml.write_text(yaml.safe_dump(meta, sort_keys=False), encoding="utf-8")
    return pgm, yml


def load_map_server(yaml_path: str | Path) -> OccupancyGrid:
    """Read a map_server map (``.yaml`` + image) into the three states (module docstring)."""
    meta = read_map_server_yaml(yaml_path)
    if meta.origin_yaw_rad != 0.0:
        raise MapFormatError(
            f"{meta.yaml_path}: origin: yaw {meta.origin_yaw_rad} is not supported for an "
            "occupancy grid (its cells are aligned with its frame); only 0"
        )
    grid = OccupancyGrid(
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


@dataclass(frozen=True, eq=False)
class MapServerMap:
    """A map_server map as boolean masks, rows growing with y (row 0 = lowest y)."""

    yaml_path: Path
    image_path: Path
    resolution_m: float
    origin_x_m: float
    origin_y_m: float
    occupied: np.ndarray
    free: np.ndarray
    extra: dict
    #: the yaw of ``origin``: the image's rows and columns turned this much (counter-
    #: clockwise, radians) from the map_server frame's axes, about the origin point;
    #: :attr:`frame` is the image's own frame (axis-aligned, the same origin point)
    origin_yaw_rad: float = 0.0

    @property
    def frame(self) -> GridFrame:
        """Where the map's cells lie in the map's frame."""
        h, w = self.occupied.shape
        return GridFrame(h, w, self.resolution_m, self.origin_x_m, self.origin_y_m)

    @property
    def unknown(self) -> np.ndarray:
        """(H, W) bool: neither occupied nor free."""
        return ~(self.occupied | self.free)


def read_pgm(path: str | Path) -> np.ndarray:
    """Read a binary (P5) or ASCII (P2) 8-bit PGM file; top row first, as stored."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise MapFormatError(f"{path}: cannot read: {exc.strerror or exc}") from exc
    tokens: list[bytes] = []
    pos = 0
    while len(tokens) < 4:
        while pos < len(data) and data[pos : pos + 1].isspace():
            pos += 1
        if pos < len(data) and data[pos : pos + 1] == b"#":
            while pos < len(data) and data[pos : pos + 1] not in (b"\n", b"\r"):
                pos += 1
            continue
        start = pos
        while pos < len(data) and not data[pos : pos + 1].isspace() and data[pos : pos + 1] != b"#":
            pos += 1
        if start == pos:
            raise MapFormatError(f"{path}: truncated PGM header at byte {pos}")
        tokens.append(data[start:pos])
    magic = tokens[0]
    if magic not in (b"P5", b"P2"):
        raise MapFormatError(
            f"{path}: not a PGM file (magic {magic!r} at byte 0, expected P5 or P2)"
        )
    try:
        width, height, maxval = (int(t) for t in tokens[1:4])
    except ValueError as exc:
        raise MapFormatError(f"{path}: bad PGM header {tokens[1:4]!r}") from exc
    if width < 1 or height < 1 or not 0 < maxval < 256:
        raise MapFormatError(f"{path}: unsupported PGM size {width}x{height} or maxval {maxval}")
    if magic == b"P5":
        pos += 1  # exactly one whitespace byte after maxval
        need = width * height
        body = data[pos : pos + need]
        if len(body) != need:
            raise MapFormatError(
                f"{path}: PGM pixel data ends at byte {len(data)}, "
                f"expected {need} bytes from byte {pos}"
            )
        img = np.frombuffer(body, dtype=np.uint8).reshape(height, width)
    else:
        try:
            vals = np.array(data[pos:].split(), dtype=np.int64)
        except ValueError as exc:
            raise MapFormatError(f"{path}: non-numeric ASCII PGM data") from exc
        if vals.size != width * height:
            raise MapFormatError(f"{path}: {vals.size} ASCII pixels, expected {width * height}")
        img = vals.reshape(height, width).astype(np.uint8)
    if maxval != 255:
        img = np.round(img.astype(float) * 255.0 / maxval).astype(np.uint8)
    return img.copy()


def _num(doc: LineDict, key: str, path: Path, default: float | None = None) -> float:
    if key not in doc:
        if default is None:
            raise MapFormatError(f"{path}: missing key '{key}'")
        return default
    v = doc[key]
    line = doc.key_lines.get(key, doc.line)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
        raise MapFormatError(f"{path}:{line}: {key}: expected a finite number, got {v!r}")
    return float(v)


def read_map_server_yaml(yaml_path: str | Path) -> MapServerMap:
    """Read a map_server YAML and its image into occupied/free masks."""
    yaml_path = Path(yaml_path)
    try:
        doc = load_yaml_with_lines(yaml_path)
    except YamlError as exc:
        raise MapFormatError(str(exc)) from exc
    if not isinstance(doc, LineDict):
        raise MapFormatError(f"{yaml_path}: expected a mapping of map_server keys")
    if "image" not in doc or not isinstance(doc["image"], str):
        raise MapFormatError(f"{yaml_path}:{doc.line}: image: missing or not a file name")
    res = _num(doc, "resolution", yaml_path)
    if res <= 0:
        raise MapFormatError(f"{yaml_path}:{doc.key_lines['resolution']}: resolution: must be > 0")
    origin = doc.get("origin")
    oline = doc.key_lines.get("origin", doc.line)
    if (
        not isinstance(origin, list)
        or len(origin) != 3
        or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in origin)
    ):
        raise MapFormatError(f"{yaml_path}:{oline}: origin: expected [x, y, yaw]")
    negate = doc.get("negate", 0)
    if negate not in (0, 1, True, False):
        raise MapFormatError(f"{yaml_path}:{doc.key_lines.get('negate')}: negate: expected 0 or 1")
    occ_t = _num(doc, "occupied_thresh", yaml_path, 0.65)
    free_t = _num(doc, "free_thresh", yaml_path, 0.196)
    if not 0 <= free_t <= occ_t <= 1:
        raise MapFormatError(
            f"{yaml_path}: free_thresh {free_t} and occupied_thresh {occ_t} must "
            "satisfy 0 <= free_thresh <= occupied_thresh <= 1"
        )
    img_path = (yaml_path.parent / doc["image"]).resolve()
    if img_path.suffix.lower() in (".pgm", ".pnm"):
        img = read_pgm(img_path)
    else:
        raw = cv2.imread(str(img_path), cv2.IMREAD_UNCHANGED)
        if raw is None:
            raise MapFormatError(
                f"{yaml_path}:{doc.key_lines['image']}: image: cannot read {img_path}"
            )
        if raw.dtype.kind != "u":
            raise MapFormatError(
                f"{yaml_path}:{doc.key_lines['image']}: image: {img_path.name} holds "
                f"{raw.dtype} pixels; expected 8- or 16-bit grey or colour"
            )
        top = float(np.iinfo(raw.dtype).max)
        grey = raw.astype(np.float64)
        if grey.ndim == 3:
            # map_server averages the colour channels (an alpha channel is not one of them)
            grey = grey[..., :3].mean(axis=2)
        img = np.round(grey * 255.0 / top).astype(np.uint8)
    v = img.astype(np.float64)
    p = v / 255.0 if negate else (255.0 - v) / 255.0
    occupied = (p > occ_t)[::-1].copy()
    free = (p < free_t)[::-1].copy()
    extra = doc.get("reflex") or {}
    if not isinstance(extra, dict):
        raise MapFormatError(
            f"{yaml_path}:{doc.key_lines.get('reflex')}: reflex: expected a mapping"
        )
    return MapServerMap(
        yaml_path,
        img_path,
        res,
        float(origin[0]),
        float(origin[1]),
        occupied,
        free,
        extra,
        float(origin[2]),
    )
