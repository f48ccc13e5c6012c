"""ROS map_server maps (``.yaml`` + ``.pgm``/``.png``) as occupancy data and as worlds.

The map_server YAML keys honoured: ``image``, ``resolution``, ``origin`` ``[x, y, yaw]``,
``negate``, ``occupied_thresh``, ``free_thresh`` (``mode`` trinary/scale is accepted; both read
as three states here). A pixel's occupancy probability is ``p = (255 - v) / 255`` (``v / 255``
with ``negate: 1``); ``p > occupied_thresh`` is occupied, ``p < free_thresh`` free, anything
between unknown. Only ``yaw = 0`` is supported.

An optional extra key turns the map into a reflex-gym world::

    reflex:
      name: my-floor            # default: the YAML file's stem
      start: {x_m: 1.0, y_m: 2.0, heading_deg: 90}
      reflector_diameter_m: 0.08
      reflectors: [[1.2, 0.3], [4.0, 5.5], ...]     # omitted -> automatic placement

As a world, occupied *and* unknown pixels are solid (unknown space in a floor plan is the
outside of the building); the walls are the exact pixel-square boundaries between solid and
free pixels, merged into maximal horizontal and vertical segments. Without ``start`` the robot
starts at the free pixel farthest from any wall in the largest free region, facing +x.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from .geometry import Pose2D
from .world import DEFAULT_REFLECTOR_DIAMETER_M, Reflector, World
from .yaml_lines import LineDict, YamlError, load_yaml_with_lines

__all__ = ["MapServerMap", "RosMapError", "read_map_server_yaml", "read_pgm", "world_from_ros_map"]


class RosMapError(ValueError):
    """A map_server map was refused; the message names the file and the key or line."""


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
        raise RosMapError(f"{path}: cannot read: {exc.strerror or exc}") from exc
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
            raise RosMapError(f"{path}: truncated PGM header at byte {pos}")
        tokens.append(data[start:pos])
    magic = tokens[0]
    if magic not in (b"P5", b"P2"):
        raise RosMapError(f"{path}: not a PGM file (magic {magic!r} at byte 0, expected P5 or P2)")
    try:
        width, height, maxval = (int(t) for t in tokens[1:4])
    except ValueError as exc:
        raise RosMapError(f"{path}: bad PGM header {tokens[1:4]!r}") from exc
    if width < 1 or height < 1 or not 0 < maxval < 256:
        raise RosMapError(f"{path}: unsupported PGM size {width}x{height} or maxval {maxval}")
    if magic == b"P5":
        pos += 1  # exactly one whitespace byte after maxval
        need = width * height
        body = data[pos : pos + need]
        if len(body) != need:
            raise RosMapError(
                f"{path}: PGM pixel data ends at byte {len(data)}, "
                f"expected {need} bytes from byte {pos}"
            )
        img = np.frombuffer(body, dtype=np.uint8).reshape(height, width)
    else:
        try:
            vals = np.array(data[pos:].split(), dtype=np.int64)
        except ValueError as exc:
            raise RosMapError(f"{path}: non-numeric ASCII PGM data") from exc
        if vals.size != width * height:
            raise RosMapError(f"{path}: {vals.size} ASCII pixels, expected {width * height}")
        img = vals.reshape(height, width).astype(np.uint8)
    if maxval != 255:
        img = np.round(img.astype(float) * 255.0 / maxval).astype(np.uint8)
    return img.copy()


def _num(doc: LineDict, key: str, path: Path, default: float | None = None) -> float:
    if key not in doc:
        if default is None:
            raise RosMapError(f"{path}: missing key '{key}'")
        return default
    v = doc[key]
    line = doc.key_lines.get(key, doc.line)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(float(v)):
        raise RosMapError(f"{path}:{line}: {key}: expected a finite number, got {v!r}")
    return float(v)


def read_map_server_yaml(yaml_path: str | Path) -> MapServerMap:
    """Read a map_server YAML and its image into occupied/free masks."""
    yaml_path = Path(yaml_path)
    try:
        doc = load_yaml_with_lines(yaml_path)
    except YamlError as exc:
        raise RosMapError(str(exc)) from exc
    if not isinstance(doc, LineDict):
        raise RosMapError(f"{yaml_path}: expected a mapping of map_server keys")
    if "image" not in doc or not isinstance(doc["image"], str):
        raise RosMapError(f"{yaml_path}:{doc.line}: image: missing or not a file name")
    res = _num(doc, "resolution", yaml_path)
    if res <= 0:
        raise RosMapError(f"{yaml_path}:{doc.key_lines['resolution']}: resolution: must be > 0")
    origin = doc.get("origin")
    oline = doc.key_lines.get("origin", doc.line)
    if (
        not isinstance(origin, list)
        or len(origin) != 3
        or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in origin)
    ):
        raise RosMapError(f"{yaml_path}:{oline}: origin: expected [x, y, yaw]")
    if abs(float(origin[2])) > 1e-9:
        raise RosMapError(f"{yaml_path}:{oline}: origin: yaw {origin[2]} is not supported (only 0)")
    negate = doc.get("negate", 0)
    if negate not in (0, 1, True, False):
        raise RosMapError(f"{yaml_path}:{doc.key_lines.get('negate')}: negate: expected 0 or 1")
    occ_t = _num(doc, "occupied_thresh", yaml_path, 0.65)
    free_t = _num(doc, "free_thresh", yaml_path, 0.196)
    if not 0 <= free_t <= occ_t <= 1:
        raise RosMapError(
            f"{yaml_path}: free_thresh {free_t} and occupied_thresh {occ_t} must "
            "satisfy 0 <= free_thresh <= occupied_thresh <= 1"
        )
    img_path = (yaml_path.parent / doc["image"]).resolve()
    if img_path.suffix.lower() in (".pgm", ".pnm"):
        img = read_pgm(img_path)
    else:
        raw = cv2.imread(str(img_path), cv2.IMREAD_UNCHANGED)
        if raw is None:
            raise RosMapError(
                f"{yaml_path}:{doc.key_lines['image']}: image: cannot read {img_path}"
            )
        if raw.ndim == 3:
            raw = raw[..., :3].mean(axis=2)  # map_server averages the colour channels
        if raw.dtype != np.uint8:
            raw = np.round(raw.astype(float) * 255.0 / np.iinfo(raw.dtype).max)
        img = raw.astype(np.uint8)
    v = img.astype(np.float64)
    p = v / 255.0 if negate else (255.0 - v) / 255.0
    occupied = (p > occ_t)[::-1].copy()
    free = (p < free_t)[::-1].copy()
    extra = doc.get("reflex") or {}
    if not isinstance(extra, dict):
        raise RosMapError(f"{yaml_path}:{doc.key_lines.get('reflex')}: reflex: expected a mapping")
    return MapServerMap(
        yaml_path, img_path, res, float(origin[0]), float(origin[1]), occupied, free, extra
    )


def _boundary_segments(solid: np.ndarray, x0: float, y0: float, res: float) -> np.ndarray:
    """Exact solid/free pixel boundaries, merged into maximal axis-aligned runs."""
    h, w = solid.shape
    padded = np.ones((h + 2, w + 2), dtype=bool)
    padded[1:-1, 1:-1] = solid
    segs = []
    # horizontal edges: between padded rows r and r+1 -> y = y0 + r*res
    hdiff = padded[1:, 1:-1] != padded[:-1, 1:-1]  # (h+1, w)
    for r in np.flatnonzero(hdiff.any(axis=1)):
        row = np.concatenate([[False], hdiff[r], [False]]).astype(np.int8)
        d = np.diff(row)
        for a, b in zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1), strict=True):
            y = y0 + r * res
            segs.append((x0 + a * res, y, x0 + b * res, y))
    vdiff = padded[1:-1, 1:] != padded[1:-1, :-1]  # (h, w+1)
    for c in np.flatnonzero(vdiff.any(axis=0)):
        col = np.concatenate([[False], vdiff[:, c], [False]]).astype(np.int8)
        d = np.diff(col)
        for a, b in zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1), strict=True):
            x = x0 + c * res
            segs.append((x, y0 + a * res, x, y0 + b * res))
    return np.array(segs, dtype=float).reshape(-1, 4)


def world_from_ros_map(
    yaml_path: str | Path, place_reflectors: bool = True, seed: int = 0
) -> World:
    """Turn a map_server map into a :class:`World` (see the module docstring)."""
    from .world_format import (
        _Ctx,
        _pose,  # shared pose validation
    )

    m = read_map_server_yaml(yaml_path)
    solid = ~m.free
    if not m.free.any():
        raise RosMapError(f"{m.yaml_path}: the map has no free pixel")
    segs = _boundary_segments(solid, m.origin_x_m, m.origin_y_m, m.resolution_m)
    extra = m.extra
    ctx = _Ctx(m.yaml_path)
    if "start" in extra:
        start, _ = _pose(
            ctx, extra["start"], "reflex.start", getattr(extra, "key_lines", {}).get("start")
        )
        iy = int(math.floor((start.y_m - m.origin_y_m) / m.resolution_m))
        ix = int(math.floor((start.x_m - m.origin_x_m) / m.resolution_m))
        if not (0 <= iy < m.free.shape[0] and 0 <= ix < m.free.shape[1]) or not m.free[iy, ix]:
            raise RosMapError(
                f"{m.yaml_path}: reflex.start: ({start.x_m}, {start.y_m}) is not on a free pixel"
            )
    else:
        _, labels = cv2.connectedComponents(m.free.astype(np.uint8), connectivity=4)
        sizes = np.bincount(labels.ravel())
        sizes[0] = 0 if not m.free[labels == 0].any() else sizes[0]
        largest = int(np.argmax(sizes))
        region = labels == largest
        dist = cv2.distanceTransform(region.astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
        iy, ix = np.unravel_index(int(np.argmax(dist)), dist.shape)
        start = Pose2D(
            m.origin_x_m + (ix + 0.5) * m.resolution_m,
            m.origin_y_m + (iy + 0.5) * m.resolution_m,
            0.0,
        )
    name = extra.get("name", m.yaml_path.stem)
    if not isinstance(name, str):
        raise RosMapError(f"{m.yaml_path}: reflex.name: must be text")
    diameter = float(extra.get("reflector_diameter_m", DEFAULT_REFLECTOR_DIAMETER_M))
    walls = tuple(s.reshape(2, 2) for s in segs)
    world = World(
        name=name,
        description=f"ROS map_server map {m.yaml_path.name} ({m.free.shape[1]}x{m.free.shape[0]} px at {m.resolution_m} m)",
        walls=walls,
        start_pose=start,
        source=str(m.yaml_path),
    )
    refl = extra.get("reflectors")
    if refl is not None:
        if not isinstance(refl, list):
            raise RosMapError(f"{m.yaml_path}: reflex.reflectors: expected a list of [x, y]")
        out = []
        for i, r in enumerate(refl):
            if not (
                isinstance(r, list) and len(r) == 2 and all(isinstance(v, (int, float)) for v in r)
            ):
                raise RosMapError(
                    f"{m.yaml_path}: reflex.reflectors[{i}]: expected [x, y], got {r!r}"
                )
            out.append(Reflector(float(r[0]), float(r[1]), diameter))
        return world.with_reflectors(out)
    if place_reflectors:
        from .reflector_placement import place_reflectors as _place

        plan = _place(world, diameter_m=diameter, seed=seed)
        return world.with_reflectors(plan.reflectors)
    return world
