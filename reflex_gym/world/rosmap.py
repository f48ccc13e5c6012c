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
starts at the free pixel farthest from any wall (or the image's edge) in the largest free region
that does not reach the image's edge, facing +x (:func:`default_start`).

An ``origin`` with a yaw turns the image's rows and columns from the map_server frame's
axes. The world is then built in the image's own frame (its axes along the rows and columns,
the same origin point): ``reflex.start`` and ``reflex.reflectors``, given in the map_server
frame, are turned into it, and the world's coordinates (the ground truth, its pictures) are
the image's.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import cv2
import numpy as np

from reflex_gym.geometry import GridFrame, Pose2D
from reflex_gym.mapping.distance import exact_distance_cells
from reflex_gym.mapping.map_files import MapFormatError, MapServerMap, read_map_server_yaml
from reflex_gym.world.format import _Ctx, _pose
from reflex_gym.world.model import DEFAULT_REFLECTOR_DIAMETER_M, Reflector, World
from reflex_gym.world.pixel_raycast import PixelWalls
from reflex_gym.world.placement import place_reflectors as _place

__all__ = [
    "ENCLOSED_SHARE",
    "boundary_segments",
    "default_start",
    "world_from_ros_map",
    "world_from_solid",
]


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


#: :func:`default_start` prefers the largest free region that does not reach the image's
#: edge when it has at least this share of the largest region's pixels
ENCLOSED_SHARE = 0.25


def default_start(free: np.ndarray, frame: GridFrame) -> Pose2D:
    """Where a map without ``reflex.start`` starts the robot, facing +x: the free pixel
    farthest from anything solid, the image's edge included, in the largest free region
    (4-connected); or in the largest region that does not reach the image's edge, when it
    has at least :data:`ENCLOSED_SHARE` of that one's pixels. A region reaching the edge
    is free space the image cuts off: the white paper round a floor plan drawn with its
    outer walls closed, not a room (a plan whose outer doors are open, or a SLAM map with
    a gap in its outer wall, is one region with the paper round it: its largest).
    ``free``: (H, W) bool, rows growing with y, at ``frame``."""
    n, labels = cv2.connectedComponents(free.astype(np.uint8), connectivity=4)
    sizes = np.bincount(labels.ravel(), minlength=n).astype(np.int64)
    sizes[0] = 0  # label 0 is the solid pixels
    inside = sizes.copy()
    edge = np.unique(np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]]))
    inside[edge] = 0
    best = int(np.argmax(sizes))
    if inside.max() >= ENCLOSED_SHARE * sizes[best]:
        best = int(np.argmax(inside))
    region = labels == best
    # a border of solid pixels: the edge of the image bounds the world as a wall does
    padded = np.pad(region.astype(np.uint8), 1)
    dist = exact_distance_cells(padded)[1:-1, 1:-1]
    iy, ix = np.unravel_index(int(np.argmax(dist)), dist.shape)
    return Pose2D(*frame.centre_of(int(iy), int(ix)), 0.0)


def _to_image_frame(m: MapServerMap) -> Pose2D | None:
    """The map_server frame in the image's frame (:attr:`MapServerMap.frame`) when
    ``origin`` has a yaw: the turn by ``-yaw`` about the origin point (``compose`` it with a
    pose, or ``transform_points``, to move them into the world); ``None`` without one."""
    if m.origin_yaw_rad == 0.0:
        return None
    origin = Pose2D(m.origin_x_m, m.origin_y_m, 0.0)
    # p_image = R(-yaw) (p - o) + o
    return origin.compose(Pose2D(0.0, 0.0, -m.origin_yaw_rad)).compose(origin.inverse())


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
    to_image = _to_image_frame(m)
    if "start" in extra:
        start, _ = _pose(
            ctx, extra["start"], "reflex.start", getattr(extra, "key_lines", {}).get("start")
        )
        if to_image is not None:
            start = to_image.compose(start)
        iy, ix = m.frame.cell_of(start.x_m, start.y_m)
        if not m.frame.contains(iy, ix) or not m.free[iy, ix]:
            raise MapFormatError(
                f"{m.yaml_path}: reflex.start: ({start.x_m}, {start.y_m}) is not on a free pixel"
            )
    else:
        start = default_start(m.free, m.frame)
    name = extra.get("name", m.yaml_path.stem)
    if not isinstance(name, str):
        raise MapFormatError(f"{m.yaml_path}: reflex.name: must be text")
    diameter = float(extra.get("reflector_diameter_m", DEFAULT_REFLECTOR_DIAMETER_M))
    world = world_from_solid(
        solid,
        m.frame,
        start,
        name,
        f"ROS map_server map {m.yaml_path.name} ({m.free.shape[1]}x{m.free.shape[0]} px at "
        f"{m.resolution_m} m)"
        + (
            f"; the image's frame: the map_server frame turned by {-m.origin_yaw_rad:g} rad"
            " about the origin"
            if m.origin_yaw_rad
            else ""
        ),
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
            x, y = float(r[0]), float(r[1])
            if to_image is not None:
                x, y = (float(v) for v in to_image.transform_points(np.array([x, y])))
            out.append(Reflector(x, y, diameter))
        return world.with_reflectors(out)
    if place_reflectors:
        plan = _place(world, diameter_m=diameter, seed=seed)
        return world.with_reflectors(plan.reflectors)
    return world
