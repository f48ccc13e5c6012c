"""Pictures of worlds, scans and maps, drawn with OpenCV (no matplotlib needed).

Images are BGR uint8 arrays with the world's +y pointing up; ``Canvas`` maps metres to
pixels. Colours: walls black, obstacles dark grey, shiny surfaces orange, reflectors blue
discs, the start pose a blue square with a heading tick, scan beams light red, beams that
carry the reflector bit green, hit points red.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import cv2
import imageio_ffmpeg
import numpy as np

from reflex_gym.geometry import GridFrame, Pose2D
from reflex_gym.scan import S300_ANGLES_RAD, Scan
from reflex_gym.world.model import World
from reflex_gym.world.raster import GroundTruthRaster

__all__ = [
    "SCAN_LEGEND_BGR",
    "Canvas",
    "LegendItem",
    "annotate",
    "crop_known",
    "draw_poses",
    "draw_scan",
    "draw_world",
    "map_vs_truth_image",
    "save_image",
    "truth_in_map_cells",
    "write_video",
]

_WALL = (0, 0, 0)
_OBSTACLE = (90, 90, 90)
_SHINY = (0, 140, 255)
_REFLECTOR = (200, 80, 0)
_POSE = (255, 0, 0)
_BEAM = (190, 190, 255)
_BEAM_REFLECTOR = (0, 170, 0)
_HIT = (0, 0, 220)
_TEXT = (40, 40, 40)

#: the legend of :func:`draw_scan`'s colours (BGR)
SCAN_LEGEND_BGR = [
    ("beam", _BEAM, "line"),
    ("beam with the reflector bit", _BEAM_REFLECTOR, "line"),
    ("hit point", _HIT, "box"),
    ("scanner", _POSE, "square"),
]


@dataclass
class Canvas:
    """A white image covering a world rectangle at ``pixels_per_m``."""

    x_min_m: float
    y_min_m: float
    x_max_m: float
    y_max_m: float
    pixels_per_m: float = 80.0
    image: np.ndarray | None = None

    def __post_init__(self) -> None:
        w = max(1, int(math.ceil((self.x_max_m - self.x_min_m) * self.pixels_per_m)))
        h = max(1, int(math.ceil((self.y_max_m - self.y_min_m) * self.pixels_per_m)))
        if w * h > 40_000_000:
            raise ValueError(f"image of {w}x{h} pixels is too large; lower pixels_per_m")
        if self.image is None:
            self.image = np.full((h, w, 3), 255, dtype=np.uint8)

    @classmethod
    def for_world(cls, world: World, margin_m: float = 0.5, max_pixels: int = 1600) -> Canvas:
        """A canvas holding ``world`` with ``margin_m``, at most ``max_pixels`` on its long side."""
        x0, y0, x1, y1 = world.bounds
        span = max(x1 - x0, y1 - y0) + 2 * margin_m
        ppm = min(100.0, max_pixels / span)
        return cls(x0 - margin_m, y0 - margin_m, x1 + margin_m, y1 + margin_m, ppm)

    def px(self, xy: np.ndarray) -> np.ndarray:
        """(N, 2) metres -> (N, 2) int32 pixel coordinates (column, row)."""
        p = np.asarray(xy, dtype=float).reshape(-1, 2)
        col = (p[:, 0] - self.x_min_m) * self.pixels_per_m
        row = (self.y_max_m - p[:, 1]) * self.pixels_per_m
        return np.round(np.column_stack([col, row])).astype(np.int32)

    def radius_px(self, r_m: float) -> int:
        """A length in metres as pixels (at least 1)."""
        return max(1, int(round(r_m * self.pixels_per_m)))


def _draw_pose(
    canvas: Canvas, pose: Pose2D, colour: tuple[int, int, int], size_m: float = 0.15
) -> None:
    img = canvas.image
    c = canvas.px([[pose.x_m, pose.y_m]])[0]
    h = canvas.radius_px(size_m)
    cv2.rectangle(img, tuple(int(v) for v in c - h), tuple(int(v) for v in c + h), colour, 2)
    tip = canvas.px(
        [
            [
                pose.x_m + 2.5 * size_m * math.cos(pose.heading_rad),
                pose.y_m + 2.5 * size_m * math.sin(pose.heading_rad),
            ]
        ]
    )[0]
    cv2.line(img, tuple(int(v) for v in c), tuple(int(v) for v in tip), colour, 2, cv2.LINE_AA)


def draw_world(
    world: World, canvas: Canvas | None = None, *, labels: bool = True, reference_poses: bool = True
) -> Canvas:
    """Draw ``world``'s ground truth: walls, obstacles, shiny surfaces, reflectors, start."""
    canvas = canvas or Canvas.for_world(world)
    img = canvas.image
    thick = max(2, canvas.radius_px(0.03))
    for o in world.obstacles:
        cv2.fillPoly(img, [canvas.px(o)], _OBSTACLE, cv2.LINE_AA)
    for w in world.walls:
        cv2.polylines(img, [canvas.px(w)], False, _WALL, thick, cv2.LINE_AA)
    for s in world.shiny:
        cv2.polylines(img, [canvas.px(s)], False, _SHINY, thick, cv2.LINE_AA)
    for r in world.reflectors:
        c = canvas.px([[r.x_m, r.y_m]])[0]
        cv2.circle(
            img,
            (int(c[0]), int(c[1])),
            max(3, canvas.radius_px(r.radius_m)),
            _REFLECTOR,
            -1,
            cv2.LINE_AA,
        )
    if reference_poses:
        for rp in world.reference_poses:
            c = canvas.px([[rp.pose.x_m, rp.pose.y_m]])[0]
            cv2.circle(img, (int(c[0]), int(c[1])), 4, (0, 120, 0), 1, cv2.LINE_AA)
            if labels:
                cv2.putText(
                    img,
                    rp.label,
                    (int(c[0]) + 6, int(c[1]) - 6),
                    cv2.FONT_HERSHEY_SIMPLEX,
                    0.4,
                    (0, 110, 0),
                    1,
                    cv2.LINE_AA,
                )
    _draw_pose(canvas, world.start_pose, _POSE)
    if labels:
        _scale_bar(canvas)
        cv2.putText(
            img,
            f"{world.name}: {len(world.reflectors)} reflectors",
            (10, 22),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.6,
            _TEXT,
            1,
            cv2.LINE_AA,
        )
    return canvas


def _scale_bar(canvas: Canvas) -> None:
    img = canvas.image
    h = img.shape[0]
    length = canvas.radius_px(1.0)
    cv2.line(img, (10, h - 12), (10 + length, h - 12), _TEXT, 2)
    cv2.putText(
        img, "1 m", (14 + length, h - 8), cv2.FONT_HERSHEY_SIMPLEX, 0.45, _TEXT, 1, cv2.LINE_AA
    )


def draw_scan(
    canvas: Canvas,
    scan: Scan,
    sensor_pose: Pose2D,
    *,
    max_range_m: float = 29.96,
    no_return_length_m: float = 1.0,
    label: bool = True,
) -> Canvas:
    """Overlay ``scan`` taken at ``sensor_pose`` (world frame): beams, hits, reflector beams."""
    img = canvas.image
    origin = canvas.px([[sensor_pose.x_m, sensor_pose.y_m]])[0]
    ang = sensor_pose.heading_rad + S300_ANGLES_RAD
    valid = scan.valid(max_range_m)
    r = np.where(valid, scan.ranges_m, no_return_length_m)
    ends = np.column_stack([sensor_pose.x_m + r * np.cos(ang), sensor_pose.y_m + r * np.sin(ang)])
    ends_px = canvas.px(ends)
    o = (int(origin[0]), int(origin[1]))
    for k in range(len(r)):
        if not scan.reflector[k]:
            colour = _BEAM if valid[k] else (225, 225, 225)
            cv2.line(img, o, (int(ends_px[k, 0]), int(ends_px[k, 1])), colour, 1, cv2.LINE_AA)
    for k in np.flatnonzero(scan.reflector):
        cv2.line(img, o, (int(ends_px[k, 0]), int(ends_px[k, 1])), _BEAM_REFLECTOR, 2, cv2.LINE_AA)
    for k in np.flatnonzero(valid):
        cv2.circle(img, (int(ends_px[k, 0]), int(ends_px[k, 1])), 2, _HIT, -1)
    _draw_pose(canvas, sensor_pose, _POSE)
    if not label:
        return canvas
    n_refl = int(scan.reflector.sum())
    cv2.putText(
        img,
        f"scan {scan.scan_number}: {int(valid.sum())}/541 returns, {n_refl} beams with reflector bit",
        (10, 44),
        cv2.FONT_HERSHEY_SIMPLEX,
        0.5,
        _TEXT,
        1,
        cv2.LINE_AA,
    )
    return canvas


def draw_poses(canvas: Canvas, poses: list[Pose2D], *, numbered: bool = True) -> Canvas:
    """Draw robot poses (blue squares with heading ticks), numbered 1, 2, ... in order."""
    for i, pose in enumerate(poses):
        _draw_pose(canvas, pose, _POSE)
        if numbered:
            c = canvas.px([[pose.x_m, pose.y_m]])[0]
            cv2.putText(
                canvas.image,
                str(i + 1),
                (int(c[0]) + 10, int(c[1]) + 18),
                cv2.FONT_HERSHEY_SIMPLEX,
                0.55,
                _POSE,
                2,
                cv2.LINE_AA,
            )
    return canvas


def save_image(image: np.ndarray, path: str | Path) -> Path:
    """Write an image; the format follows the suffix (``.png``). Creates parent folders."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), image):
        raise OSError(f"{path}: could not write image (unsupported suffix?)")
    return path


def write_video(frames_rgb: list[np.ndarray], path: str | Path, fps: float = 2.0) -> Path:
    """Write RGB frames to an H.264 MP4 (``yuv420p``, ``+faststart``: browsers and repository
    previews play it) with the ffmpeg that ``imageio-ffmpeg`` ships. Frames of other sizes
    are centred on a grey canvas of the largest (sizes rounded up to even). Creates parent
    folders."""
    path = Path(path)
    if not frames_rgb:
        raise ValueError(f"{path}: no frames to write")
    path.parent.mkdir(parents=True, exist_ok=True)
    h = max(f.shape[0] for f in frames_rgb)
    w = max(f.shape[1] for f in frames_rgb)
    h, w = h + h % 2, w + w % 2  # even sizes for yuv420p
    writer = imageio_ffmpeg.write_frames(
        str(path),
        (w, h),
        fps=fps,
        codec="libx264",
        pix_fmt_out="yuv420p",
        macro_block_size=2,
        output_params=["-movflags", "+faststart", "-crf", "23"],
        ffmpeg_log_level="error",
    )
    writer.send(None)  # start the encoder
    try:
        for f in frames_rgb:
            canvas = np.full((h, w, 3), 128, np.uint8)
            y0, x0 = (h - f.shape[0]) // 2, (w - f.shape[1]) // 2
            canvas[y0 : y0 + f.shape[0], x0 : x0 + f.shape[1]] = f
            writer.send(np.ascontiguousarray(canvas))
    finally:
        writer.close()
    return path


#: a legend entry: (label, colour in the image's channel order, "line" | "box" | "ring" | "square")
LegendItem = tuple[str, tuple[int, int, int], str]


def _nice_length_m(pixels_per_m: float, target_px: float = 120.0) -> float:
    """A round length (0.5, 1, 2, 5, 10, 20, 50 m) near ``target_px`` pixels."""
    want = target_px / max(pixels_per_m, 1e-9)
    for v in (0.5, 1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0):
        if v >= want * 0.6:
            return v
    return 100.0


def annotate(
    image: np.ndarray,
    title: str,
    legend: list[LegendItem],
    pixels_per_m: float | None,
    *,
    subtitle: str = "",
) -> np.ndarray:
    """``image`` with a title band above it and, below, a metre scale bar (when
    ``pixels_per_m`` is given) and a legend: a swatch and a label per entry, wrapped to the
    image's width. Colours are in the image's own channel order (RGB or BGR)."""
    h, w = image.shape[:2]
    font, ink = cv2.FONT_HERSHEY_SIMPLEX, (30, 30, 30)
    title_w = cv2.getTextSize(title, font, 0.6, 1)[0][0]
    sub_w = cv2.getTextSize(subtitle, font, 0.45, 1)[0][0] if subtitle else 0
    width = max(w, 360, title_w + 16, sub_w + 16)  # the title is never cut
    head = 26 + (18 if subtitle else 0)
    # lay out the legend rows
    rows: list[list[tuple[int, LegendItem]]] = [[]]
    x = 10
    if pixels_per_m:
        x = 10 + 200  # the scale bar takes the first row's left
    for item in legend:
        tw = cv2.getTextSize(item[0], font, 0.45, 1)[0][0] + 34
        if x + tw > width - 6 and rows[-1]:
            rows.append([])
            x = 10
        rows[-1].append((x, item))
        x += tw
    foot = 22 * len(rows) + 8
    out = np.full((head + h + foot, width, 3), 255, np.uint8)
    out[head : head + h, :w] = image
    cv2.putText(out, title, (8, 19), font, 0.6, ink, 1, cv2.LINE_AA)
    if subtitle:
        cv2.putText(out, subtitle, (8, 37), font, 0.45, (90, 90, 90), 1, cv2.LINE_AA)
    y = head + h + 18
    if pixels_per_m:
        length_m = _nice_length_m(pixels_per_m)
        px = int(round(length_m * pixels_per_m))
        px = min(px, 180)
        cv2.line(out, (10, y - 4), (10 + px, y - 4), ink, 2)
        for xe in (10, 10 + px):
            cv2.line(out, (xe, y - 9), (xe, y + 1), ink, 2)
        label = f"{length_m:g} m"
        cv2.putText(out, label, (16 + px, y), font, 0.45, ink, 1, cv2.LINE_AA)
    for r, row in enumerate(rows):
        yy = y + 22 * r
        for x0, (label, colour, kind) in row:
            c = tuple(int(v) for v in colour)
            if kind == "line":
                cv2.line(out, (x0, yy - 5), (x0 + 22, yy - 5), c, 3, cv2.LINE_AA)
            elif kind == "ring":
                cv2.circle(out, (x0 + 11, yy - 5), 7, c, 2, cv2.LINE_AA)
            elif kind == "square":
                cv2.rectangle(out, (x0 + 5, yy - 11), (x0 + 17, yy + 1), c, 2)
            else:  # a filled box with a thin outline (map colours)
                cv2.rectangle(out, (x0 + 2, yy - 12), (x0 + 22, yy + 2), c, -1)
                cv2.rectangle(out, (x0 + 2, yy - 12), (x0 + 22, yy + 2), (120, 120, 120), 1)
            cv2.putText(out, label, (x0 + 28, yy), font, 0.45, ink, 1, cv2.LINE_AA)
    return out


def crop_known(cells: np.ndarray, margin_cells: int = 20) -> np.ndarray:
    """The known part of a map (rows north up, as the map's PNG) with ``margin_cells``."""
    known = np.nonzero(cells != 128)
    if len(known[0]) == 0:
        return cells[::-1]
    r0, r1 = max(int(known[0].min()) - margin_cells, 0), int(known[0].max()) + margin_cells + 1
    c0, c1 = max(int(known[1].min()) - margin_cells, 0), int(known[1].max()) + margin_cells + 1
    return cells[r0:r1, c0:c1][::-1]


def truth_in_map_cells(
    raster: GroundTruthRaster,
    map_in_world: Pose2D,
    map_frame: GridFrame,
    rows: slice,
    cols: slice,
) -> np.ndarray:
    """The ground truth sampled at the centres of map cells ``[rows, cols]`` (the map's cells
    lie at ``map_frame`` in the map frame, which lies at ``map_in_world``), in the map's three
    values: 0 occupied, 255 reachable free, 128 elsewhere (outside the explorable area)."""
    iy, ix = np.mgrid[rows, cols]
    mx, my = map_frame.centre_of(iy.ravel(), ix.ravel())
    wxy = map_in_world.transform_points(np.column_stack([mx, my]))
    ty, tx = raster.frame.cells_of(wxy)
    h, w = raster.shape
    inside = (tx >= 0) & (tx < w) & (ty >= 0) & (ty < h)
    out = np.full(len(mx), 128, np.uint8)
    txc, tyc = np.clip(tx, 0, w - 1), np.clip(ty, 0, h - 1)
    out[inside & raster.free_connected[tyc, txc]] = 255
    out[inside & raster.occupied[tyc, txc]] = 0
    return out.reshape(iy.shape)


def map_vs_truth_image(cells: np.ndarray, truth_cells: np.ndarray, scale: int = 2) -> np.ndarray:
    """Thesis figure 4.3 as one BGR picture: the map, the ground truth and their
    differences side by side (north up). ``cells`` and ``truth_cells`` cover the same map
    cells (row 0 the lowest y). Differences: red where the map says free on a true wall or
    obstacle, blue where it shows an obstacle more than a cell from any true one (the
    reflectors' posts, which the ground truth leaves out, among them), grey where the
    explorable area was not searched."""
    m, t = cells[::-1], truth_cells[::-1]
    near_wall = cv2.dilate((t == 0).astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
    diff = np.full((*m.shape, 3), 255, np.uint8)
    diff[(t == 255) & (m == 128)] = (170, 170, 170)
    diff[near_wall & (m == 0)] = (0, 0, 0)
    diff[(t == 0) & (m == 255)] = (0, 0, 230)
    diff[(t == 255) & (m == 0) & ~near_wall] = (230, 80, 0)
    panels = [cv2.cvtColor(m, cv2.COLOR_GRAY2BGR), cv2.cvtColor(t, cv2.COLOR_GRAY2BGR), diff]
    panels = [np.repeat(np.repeat(p, scale, axis=0), scale, axis=1) for p in panels]
    head = 28
    gap = np.full((panels[0].shape[0] + head, 12, 3), 255, np.uint8)
    out = []
    for title, p in zip(("map", "ground truth", "differences"), panels, strict=True):
        top = np.full((head, p.shape[1], 3), 255, np.uint8)
        cv2.putText(top, title, (4, 20), cv2.FONT_HERSHEY_SIMPLEX, 0.6, (0, 0, 0), 1, cv2.LINE_AA)
        out += [np.vstack([top, p]), gap]
    return np.hstack(out[:-1])
