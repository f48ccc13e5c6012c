"""ROS map_server maps (``.yaml`` + ``.pgm``/``.png``) as worlds.

The file format (keys, thresholds, ``negate``) is read by
:func:`reflex_gym.mapping.map_files.read_map_server_yaml`. An optional extra key turns the map into a reflex-gym world::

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

import dataclasses
from pathlib import Path

import cv2
import numpy as np

from reflex_gym.geometry import GridFrame, Pose2D
from reflex_gym.mapping.map_files import MapFormatError, read_map_server_yaml
from reflex_gym.world.format import _Ctx, _pose
from reflex_gym.world.model import DEFAULT_REFLECTOR_DIAMETER_M, Reflector, World
from reflex_gym.world.pixel_raycast import PixelWalls
from reflex_gym.world.placement import place_reflectors as _place

__all__ = ["boundary_segments", "world_from_ros_map", "world_from_solid"]


def boundary_segments(solid: np.ndarray, x0: float, y0: float, res: float) -> np.ndarray:
    """Exact solid/free pixel boundaries, merged into maximal axis-aligned runs, each directed
    with the solid pixels on its left (so a beam from the free side meets its front face:
    ``World.walls_one_sided``). ``solid`` is (H, W) bool, rows growing with y; pixel (r, c)
    covers ``[x0 + c res, x0 + (c + 1) res] x [y0 + r res, y0 + (r + 1) res]``."""
    h, w = solid.shape
    padded = np.ones((h + 2, w + 2), dtype=bool)
    padded[1:-1, 1:-1] = solid
    segs = []
    # horizontal edges: between padded rows r and r+1 -> y = y0 + r*res
    below, above = padded[:-1, 1:-1], padded[1:, 1:-1]  # (h+1, w)
    for mask, forward in ((above & ~below, True), (below & ~above, False)):
        for r in np.flatnonzero(mask.any(axis=1)):
            d = np.diff(np.concatenate([[False], mask[r], [False]]).astype(np.int8))
            y = y0 + r * res
            for a, b in zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1), strict=True):
                xa, xb = x0 + a * res, x0 + b * res
                segs.append((xa, y, xb, y) if forward else (xb, y, xa, y))
    # vertical edges: between padded columns c and c+1 -> x = x0 + c*res
    left, right = padded[1:-1, :-1], padded[1:-1, 1:]  # (h, w+1)
    for mask, upward in ((left & ~right, True), (right & ~left, False)):
        for c in np.flatnonzero(mask.any(axis=0)):
            d = np.diff(np.concatenate([[False], mask[:, c], [False]]).astype(np.int8))
            x = x0 + c * res
            for a, b in zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1), strict=True):
                ya, yb = y0 + a * res, y0 + b * res
                segs.append((x, ya, x, yb) if upward else (x, yb, x, ya))
    return np.array(segs, dtype=float).reshape(-1, 4)


def world_from_solid(
    solid: np.ndarray,
    frame: GridFrame,
    start: Pose2D,
    name: str,
    description: str,
    *,
    segments: np.ndarray | None = None,
    one_sided: bool = True,
) -> World:
    """A world whose walls are the exact boundaries between the ``solid`` pixels ((H, W)
    bool, rows growing with y, at ``frame``) and the free ones (:func:`boundary_segments`,
    or ``segments`` computed so already: then ``one_sided`` says whether they are directed
    solid-on-the-left); no reflectors."""
    segs = (
        boundary_segments(solid, frame.origin_x_m, frame.origin_y_m, frame.resolution_m)
        if segments is None
        else segments
    )
    return World(
        name=name,
        description=description,
        walls=tuple(s.reshape(2, 2) for s in segs),
        start_pose=start,
        source=name,
        walls_one_sided=segments is None or one_sided,
        pixel_walls=PixelWalls(solid, frame) if segments is None or one_sided else None,
    )


def world_from_ros_map(
    yaml_path: str | Path, place_reflectors: bool = True, seed: int = 0
) -> World:
    """Turn a map_server map into a :class:`World` (see the module docstring)."""
    m = read_map_server_yaml(yaml_path)
    solid = ~m.free
    if not m.free.any():
        raise MapFormatError(f"{m.yaml_path}: the map has no free pixel")
    segs = boundary_segments(solid, m.origin_x_m, m.origin_y_m, m.resolution_m)
    extra = m.extra
    ctx = _Ctx(m.yaml_path)
    if "start" in extra:
        start, _ = _pose(
            ctx, extra["start"], "reflex.start", getattr(extra, "key_lines", {}).get("start")
        )
        iy, ix = m.frame.cell_of(start.x_m, start.y_m)
        if not m.frame.contains(iy, ix) or not m.free[iy, ix]:
            raise MapFormatError(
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
        start = Pose2D(*m.frame.centre_of(int(iy), int(ix)), 0.0)
    name = extra.get("name", m.yaml_path.stem)
    if not isinstance(name, str):
        raise MapFormatError(f"{m.yaml_path}: reflex.name: must be text")
    diameter = float(extra.get("reflector_diameter_m", DEFAULT_REFLECTOR_DIAMETER_M))
    world = world_from_solid(
        solid,
        m.frame,
        start,
        name,
        f"ROS map_server map {m.yaml_path.name} ({m.free.shape[1]}x{m.free.shape[0]} px at {m.resolution_m} m)",
        segments=segs,
    )
    world = dataclasses.replace(world, source=str(m.yaml_path))
    refl = extra.get("reflectors")
    if refl is not None:
        if not isinstance(refl, list):
            raise MapFormatError(f"{m.yaml_path}: reflex.reflectors: expected a list of [x, y]")
        out = []
        for i, r in enumerate(refl):
            if not (
                isinstance(r, list) and len(r) == 2 and all(isinstance(v, (int, float)) for v in r)
            ):
                raise MapFormatError(
                    f"{m.yaml_path}: reflex.reflectors[{i}]: expected [x, y], got {r!r}"
                )
            out.append(Reflector(float(r[0]), float(r[1]), diameter))
        return world.with_reflectors(out)
    if place_reflectors:
        plan = _place(world, diameter_m=diameter, seed=seed)
        return world.with_reflectors(plan.reflectors)
    return world
