"""The thesis planner (3.5.2.2-3.5.2.3): colour-sequence scanning and the perpendicular point.

1. **Nearest unsearched point.** The map, viewed as the thesis's bitmap (north up, row 0 at
   the top), is scanned horizontally (each row left to right) and vertically (each column top
   to bottom). Each line is read as runs of one colour; wherever three consecutive runs read
   White-Gray-White, White-Gray-Black, Black-Gray-White or Black-White-Gray, the end of the
   sequence is an unsearched point. Of all such points the one nearest the robot is kept.
2. **Next observation point.** On the line through the unsearched point ``b`` perpendicular
   to robot -> ``b``, at ``R_out = d1 + r_in`` from ``b`` (eqs. 3.14-3.25, written with a
   unit normal so a vertical line needs no special case): ``d1 = 0.30 m``; ``r_in`` is at most
   ``0.20 m`` and shrinks to the distance from ``b`` to the nearest obstacle pixel when one
   lies inside that circle. Of the two candidates the one whose surrounding square
   (``square_side_m``) holds fewer white pixels wins. If it lies behind an obstacle, it is
   recomputed with ``R_out = d1``; if that is still behind one, the other candidate is taken.

Where the thesis leaves a gap, the choices (parameters below, tested in
``tests/test_agents.py``):

* *Square size*: 1.0 m a side (20 pixels), about the candidates' spacing, so the two squares
  barely overlap.
* *Behind an obstacle*: the straight line from the robot to the point crosses an obstacle
  (black) pixel or leaves the known map: what the robot's straight drive would hit.
* *Which pixel is "the end of the sequence"*: the gray pixel that touches the sequence's
  white run (White-Gray-White: the last gray pixel; White-Gray-Black: the first;
  Black-Gray-White: the last; Black-White-Gray: the first), so the point lies where
  searched space meets unsearched space, where looking helps. Taking the gray pixel next
  to the black instead sends the robot to stare at the inside of obstacles whose far face
  is not mapped yet (in ``thesis-obstacles`` it took 11 steps instead of 4).
* *Leaks*: a white run shorter than ``min_white_run_px`` (3 pixels, 15 cm) does not count
  as white: grazing beams leave single white pixels on the far side of walls, which would
  read Black-White-Gray and send the robot to look behind every wall.
* *Walls with holes*: a wall drawn from grazing beams is a band two pixels thick with white
  holes, and an unknown pixel behind such a hole reads White-Gray-... although nobody can see
  it. For the scan, white pixels touching a black one (8-neighbours) count as black, which
  seals those bands; doors lose 10 cm of their width in the scan only.
* *Specks*: single unseen pixels inside searched space (diverging beams leave them far from
  the scanner) are filled before scanning (an unseen pixel between two white ones on
  opposite sides, :func:`~reflex_gym.mapping.clearance.speck_cells`); otherwise every such
  speck reads White-Gray-White and the robot would be sent to each one.
* *A point the robot cannot stand on or drive to*: the env takes targets only in known free
  space with room for the body, and the robot gets there by straight legs, turning only
  where it has room (:class:`reflex_gym.motion.paths.DriveCheck`). When the thesis's point
  is not such a target, the nearest one within
  ``nudge_m`` (0.75 m: the point often lies by a wall, farther than that from where the robot
  can stop and turn) of it is taken; when there is none, the next nearest unsearched point
  more than ``nudge_m`` from the failed ones is tried (up to ``max_candidates``).
* *The list is not mirror-symmetric*: Black-White-Gray is matched but Gray-White-Black is
  not, so with the scans running left to right and top to bottom, an unsearched area to the
  left of (or above) a white run that ends at a wall is never found: the thesis planner stops
  short in such worlds by construction. ``sequences=MIRRORED_SEQUENCES`` adds the mirror
  image; the default stays the thesis's.
* *Memory*: an unsearched point chosen twice (the robot went to look and it is still
  unsearched), or whose target did not move the robot, is skipped for the rest of the
  episode (``blacklist_radius_m`` around it). Without this the thesis loop can send the
  robot to the same unobservable pixel for ever. A *target* the robot went to that showed
  nothing new (fewer than :attr:`ColourSequenceAgent.MIN_NEW_CELLS` cells seen free that
  were unknown: cells turned black are not searched space) is not taken
  again (``blacklist_radius_m`` around it), whichever unsearched point it would serve:
  the points along an unseen aisle or behind a shelf are many, and each one nudged to the
  same reachable cell sent the robot back across the floor to look from there once more
  (a 40 m floor: 19 moves and 2 km for 0.5 % of its area, until the step limit).
* *What is left to search*: colour sequences also fire at gaps that grazing beams leave
  along walls and at slivers nobody can see into, and the thesis has no rule for stopping
  other than the occupied map check. Only points within 0.3 m of a frontier cluster (the
  shared definition the env's "nothing reachable left" uses) count; when none is usable,
  the nearest cluster's goal is taken, one the robot system can drive to from here or, when
  there is none, from where the robot stood at its last decisions (it drives back the way it
  came: :meth:`reflex_gym.motion.mover.Mover.retrace_route`), and when the robot stands in a
  pocket whose way in narrowed on the map, one seen from those places
  (:func:`reflex_gym.motion.way_back.goals_from_earlier_stops`) (``at_frontiers=False``: the
  thesis's points as they are).
* *The environment area for the occupied map check* is held by the env (the world's area),
  not the agent: the agent only proposes points.

With no unsearched point left (or none usable) the agent goes to the nearest frontier goal
it has not stood at (within the env's ``VISITED_RADIUS_M``), skipped or not: the env counts
that cluster as unsearched until the robot has looked from there. With none left either it
names its own position: the env then stops 5 s and its termination (the occupied map check,
or no reachable unsearched area) ends the episode.
"""

from __future__ import annotations

import math
from typing import Any

import cv2
import numpy as np

from reflex_gym.agents.base import (
    MapAgent,
    MapView,
    episode_map,
    near_any,
    observed_reachability,
    remember_position,
    set_non_negative,
)
from reflex_gym.envs.explore import VISITED_RADIUS_M
from reflex_gym.mapping.frontiers import (
    DEFAULT_MIN_CLUSTER_M,
    FrontierCluster,
    LazyFrontierClusters,
    seal_walls,
)
from reflex_gym.mapping.occupancy import FREE, OCCUPIED, UNKNOWN
from reflex_gym.mapping.reachability import Reachability
from reflex_gym.motion.paths import DriveCheck
from reflex_gym.motion.way_back import goals_from_earlier_stops
from reflex_gym.robot import RobotParameters, SpaceNeeds

__all__ = [
    "MIRRORED_SEQUENCES",
    "THESIS_SEQUENCES",
    "ColourSequenceAgent",
    "seal_walls",
    "unsearched_points",
]

W, G, B = int(FREE), int(UNKNOWN), int(OCCUPIED)
#: the thesis's four colour sequences (scan order), each with its unsearched point:
#: ``(run, last)`` = the first (``last=False``) or last (``True``) pixel of run ``run`` (0-2),
#: always the gray pixel that touches the sequence's white run
THESIS_SEQUENCES: tuple[tuple[tuple[int, int, int], tuple[int, bool]], ...] = (
    ((W, G, W), (1, True)),
    ((W, G, B), (1, False)),
    ((B, G, W), (1, True)),
    ((B, W, G), (2, False)),
)
#: the mirror image of Black-White-Gray, which the thesis's list lacks (its other three are
#: their own mirrors or each other's): with it, frontiers facing left or up are found too
MIRRORED_SEQUENCES = (*THESIS_SEQUENCES, ((G, W, B), (0, True)))


def _line_points(
    lines: np.ndarray, sequences, min_white_run: int = 1
) -> tuple[np.ndarray, np.ndarray]:
    """(line index, position) of the unsearched points in each row of ``lines`` (L, N);
    white runs shorter than ``min_white_run`` pixels do not count as white."""
    n_lines, n = lines.shape
    # a sentinel value ends every line, so no run spans two lines
    flat = np.concatenate([lines, np.full((n_lines, 1), 1, lines.dtype)], axis=1).ravel()
    starts = np.concatenate([[0], np.flatnonzero(flat[1:] != flat[:-1]) + 1])
    vals = flat[starts].astype(np.int16)
    lengths = np.diff(np.append(starts, len(flat)))
    vals[(vals == W) & (lengths < min_white_run)] = -1  # a leak, not searched space
    if len(vals) < 3:
        return np.empty(0, np.int64), np.empty(0, np.int64)
    v0, v1, v2 = vals[:-2], vals[1:-1], vals[2:]
    picks = []
    ends = np.append(starts[1:], len(flat)) - 1
    for (a, b, c), (run, last) in sequences:
        k = np.flatnonzero((v0 == a) & (v1 == b) & (v2 == c))
        picks.append((ends if last else starts)[k + run])
    idx = np.concatenate(picks) if picks else np.empty(0, np.int64)
    return idx // (n + 1), idx % (n + 1)


def unsearched_points(
    cells: np.ndarray, sequences=THESIS_SEQUENCES, min_white_run_px: int = 1
) -> np.ndarray:
    """(K, 2) ``(iy, ix)`` cells (observation rows: row 0 the lowest y) that the colour
    sequences mark as unsearched, from the horizontal and the vertical scan of the north-up
    bitmap; duplicates removed. White runs shorter than ``min_white_run_px`` pixels do not
    count as white (see :class:`ColourSequenceAgent`)."""
    img = cells[::-1]  # the thesis's bitmap: north up
    h = img.shape[0]
    r, c = _line_points(img, sequences, min_white_run_px)  # horizontal: rows, left to right
    # vertical: columns, top down
    vc, vr = _line_points(np.ascontiguousarray(img.T), sequences, min_white_run_px)
    # duplicates (a point found by both scans) removed on flat indices: 1-D unique of a few
    # hundred numbers is cheap, a mask or a 2-D unique over the window is not
    w = cells.shape[1]
    flat = np.unique(np.concatenate([(h - 1 - r) * w + c, (h - 1 - vr) * w + vc]))
    return np.stack([flat // w, flat % w], axis=1).reshape(-1, 2)


class ColourSequenceAgent(MapAgent):
    """The thesis's planner as an agent (module docstring: the method and the choices).

    Args:
        map_resolution_m: the env's cell size.
        params: the robot (its radius decides valid targets).
        d1_m: the safety distance ``d1`` (thesis: 30 cm).
        r_in_max_m: the largest ``r_in`` (thesis: 20 cm).
        square_side_m: side of the squares whose white pixels are counted.
        nudge_m: how far from the thesis's point a valid target may be taken.
        max_candidates: unsearched points tried per decision, nearest first (points within
            ``nudge_m`` of one that failed are skipped without counting).
        blacklist_radius_m: unsearched points this close to a skipped one are skipped too.
        failed_target_radius_m: targets this close to one that did not move the robot at
            all (no room to turn, no path from where it stands) are not tried again (the
            env's own radius for its "nothing reachable left" ending).
        min_white_run_px: shorter white runs do not count as white.
        sequences: the colour sequences (default: the thesis's four).
        at_frontiers: only unsearched points within ``frontier_radius_m`` of a frontier
            cluster (:mod:`reflex_gym.mapping.frontiers`, the definition the env ends
            episodes by) count, and with none usable the nearest cluster's goal is taken; so
            the planner and the env agree on what is left. ``False``: the thesis's points as
            they are.
        min_frontier_m: the smallest frontier cluster it looks at, metres (the env's
            0.5 m by default). A gap of 0.5-0.6 m behind furniture or between shelves shows
            a frontier of only 0.4-0.5 m once its jamb cells count as the wall's band, and
            the space behind it is seen only from there; 0.35 m looks there too (measured
            in the README's "Real floors": more floors searched to 95 %, longer paths, and
            one floor of 36 ended by the step limit).
    """

    def __init__(
        self,
        map_resolution_m: float = 0.05,
        params: RobotParameters | None = None,
        *,
        d1_m: float = 0.30,
        r_in_max_m: float = 0.20,
        square_side_m: float = 1.0,
        nudge_m: float = 0.75,
        max_candidates: int = 25,
        blacklist_radius_m: float = 0.25,
        failed_target_radius_m: float = 1.0,
        min_white_run_px: int = 3,
        sequences=THESIS_SEQUENCES,
        at_frontiers: bool = True,
        frontier_radius_m: float = 0.3,
        min_frontier_m: float = DEFAULT_MIN_CLUSTER_M,
    ) -> None:
        super().__init__(map_resolution_m, params)
        set_non_negative(
            self,
            d1_m=d1_m,
            r_in_max_m=r_in_max_m,
            square_side_m=square_side_m,
            nudge_m=nudge_m,
            blacklist_radius_m=blacklist_radius_m,
            failed_target_radius_m=failed_target_radius_m,
            min_frontier_m=min_frontier_m,
        )
        self.max_candidates = int(max_candidates)
        self.at_frontiers = bool(at_frontiers)
        self.frontier_radius_m = float(frontier_radius_m)
        self.sequences = tuple(sequences)
        self.min_white_run_px = int(min_white_run_px)

    def new_memory(self) -> dict[str, Any]:
        return {
            "blacklist": [],
            "failed_targets": [],
            "last_target": None,
            "last_point": None,
            "last_pose": None,
            "chosen": [],
            # targets the robot went to that showed nothing new
            "fruitless": [],
        }

    #: a move after which the map has seen fewer cells free than this (0.05 m^2 at 5 cm)
    #: searched nothing: cells that turned black (a wall seen again, a cell thicker with the
    #: thesis's rule) and walls behind walls are not searched space
    MIN_NEW_CELLS = 20

    # -- the thesis's geometry ------------------------------------------------------------------
    def r_in(self, reach: Reachability, b_xy: tuple[float, float]) -> float:
        """``r_in``: ``r_in_max_m``, or less when an obstacle pixel lies inside the circle."""
        res = reach.frame.resolution_m
        ly, lx = reach.to_local(*b_xy)
        k = int(math.ceil(self.r_in_max_m / res)) + 1
        y0, y1 = max(ly - k, 0), min(ly + k + 1, reach.cells.shape[0])
        x0, x1 = max(lx - k, 0), min(lx + k + 1, reach.cells.shape[1])
        ys, xs = np.nonzero(reach.cells[y0:y1, x0:x1] == OCCUPIED)
        if len(ys) == 0:
            return self.r_in_max_m
        d = np.hypot(ys + y0 - ly, xs + x0 - lx).min() * res
        return float(min(self.r_in_max_m, d))

    @staticmethod
    def perpendicular_points(
        robot_xy: tuple[float, float], b_xy: tuple[float, float], r_out_m: float
    ) -> tuple[tuple[float, float], tuple[float, float]]:
        """Eqs. 3.24-3.25: the two points on the perpendicular to robot -> b through b, at
        ``r_out_m`` from b."""
        dx, dy = b_xy[0] - robot_xy[0], b_xy[1] - robot_xy[1]
        n = math.hypot(dx, dy)
        if n < 1e-9:
            nx, ny = 1.0, 0.0
        else:
            nx, ny = -dy / n, dx / n
        return (
            (b_xy[0] + r_out_m * nx, b_xy[1] + r_out_m * ny),
            (b_xy[0] - r_out_m * nx, b_xy[1] - r_out_m * ny),
        )

    def white_in_square(self, reach: Reachability, xy: tuple[float, float]) -> int:
        """White (searched) pixels in the square of ``square_side_m`` around ``xy``."""
        half = int(round(self.square_side_m / reach.frame.resolution_m / 2))
        ly, lx = reach.to_local(*xy)
        y0, y1 = max(ly - half, 0), max(min(ly + half, reach.cells.shape[0]), 0)
        x0, x1 = max(lx - half, 0), max(min(lx + half, reach.cells.shape[1]), 0)
        return int(np.count_nonzero(reach.cells[y0:y1, x0:x1] == FREE))

    def observation_point(
        self, reach: Reachability, b_xy: tuple[float, float]
    ) -> tuple[tuple[float, float], str]:
        """The thesis's next observation point for unsearched point ``b_xy`` and how it was
        found (``"fewer white"``, ``"R_out = d1"`` or ``"other candidate"``)."""
        robot = reach.robot_xy
        r_in = self.r_in(reach, b_xy)
        p1, p2 = self.perpendicular_points(robot, b_xy, self.d1_m + r_in)
        if self.white_in_square(reach, p2) < self.white_in_square(reach, p1):
            p1, p2 = p2, p1
        if not reach.occupied_between(robot, p1):
            return p1, "fewer white"
        q1, q2 = self.perpendicular_points(robot, b_xy, self.d1_m)
        q = (
            q1
            if math.hypot(q1[0] - p1[0], q1[1] - p1[1]) <= math.hypot(q2[0] - p1[0], q2[1] - p1[1])
            else q2
        )
        if not reach.occupied_between(robot, q):
            return q, "R_out = d1"
        return p2, "other candidate"

    # -- the decision ----------------------------------------------------------------------------
    def decide(self, view: MapView, memory: dict[str, Any]) -> tuple[np.ndarray, dict[str, Any]]:
        here = (view.x_m, view.y_m)
        last = memory["last_point"]
        # the map followed from the last decision: how many cells it has seen free since
        observed = episode_map(memory)
        reach = observed_reachability(view, self.params, observed)
        if last is not None and memory["last_pose"] is not None:
            lx, ly = memory["last_pose"]
            if math.hypot(here[0] - lx, here[1] - ly) < 0.05:
                memory["blacklist"].append(last)  # the target did not move the robot
                if memory["last_target"] is not None:
                    memory["failed_targets"].append(memory["last_target"])
            elif observed.newly_free < self.MIN_NEW_CELLS and self.at_frontiers:
                # going there showed nothing new: not that point, nor the rest of its frontier,
                # nor that place for another point
                memory["blacklist"].append(last)
                memory["blacklist"].extend(memory.get("last_cluster_xy", []))
                if memory["last_target"] is not None:
                    memory.setdefault("fruitless", []).append(memory["last_target"])
        memory.setdefault("stood", []).append(here)
        came_from = remember_position(memory, here)

        def near_failed_target(xy: tuple[float, float]) -> bool:
            """Near a target that did not move the robot."""
            return near_any(xy, memory["failed_targets"], self.failed_target_radius_m)

        def near_failed(xy: tuple[float, float]) -> bool:
            """Near such a target, or one that showed nothing new."""
            return near_failed_target(xy) or near_any(
                xy, memory.get("fruitless"), self.blacklist_radius_m
            )

        rows, cols = reach.rows, reach.cols
        pts = unsearched_points(seal_walls(reach.cells), self.sequences, self.min_white_run_px)
        explanation: dict[str, Any] = {"unsearched_points": len(pts)}
        # the frontier clusters; their goals are looked for only when no colour-sequence
        # point is usable
        found = (
            LazyFrontierClusters(reach, min_cluster_m=self.min_frontier_m)
            if self.at_frontiers
            else None
        )
        cluster_cells = [found.cells(i) for i in range(len(found))] if found is not None else []
        if self.at_frontiers and len(pts):
            # only what the env counts as unsearched: points at a frontier cluster
            pts = pts[
                _near_cells(
                    reach.cells.shape,
                    cluster_cells,
                    pts,
                    self.frontier_radius_m / view.resolution_m,
                )
            ]
            explanation["at_frontiers"] = len(pts)
        if len(pts):
            xy = np.column_stack(view.centre_of(pts[:, 0] + rows.start, pts[:, 1] + cols.start))
            d = np.hypot(xy[:, 0] - here[0], xy[:, 1] - here[1])
            if memory["blacklist"]:
                bl = np.asarray(memory["blacklist"])
                near_bl = (
                    np.hypot(xy[:, None, 0] - bl[None, :, 0], xy[:, None, 1] - bl[None, :, 1])
                    <= self.blacklist_radius_m
                ).any(axis=1)
                d = np.where(near_bl, np.inf, d)
            order = np.argsort(d, kind="stable")
            # a target must be one the robot system can drive to (turning where it has room)
            drive = DriveCheck.from_reachability(
                reach, SpaceNeeds.of(self.params), view.heading_rad
            )
            failed: list[tuple[float, float]] = []
            tried = 0
            for i in order:
                if not np.isfinite(d[i]) or tried >= self.max_candidates:
                    break
                b = (float(xy[i, 0]), float(xy[i, 1]))
                if any(math.hypot(b[0] - f[0], b[1] - f[1]) <= self.nudge_m for f in failed):
                    continue  # a neighbour of a point that just failed fails the same way
                tried += 1
                point, how = self.observation_point(reach, b)
                target = (
                    point if reach.is_target(*point) else reach.nearest_target(*point, self.nudge_m)
                )
                if target is None or near_failed(target) or not drive(target):
                    failed.append(b)
                    continue
                if near_any(b, memory["chosen"], self.blacklist_radius_m):
                    # chosen before and still unsearched: one more look, then skip it
                    memory["blacklist"].append(b)
                memory["chosen"].append(b)
                memory["last_point"], memory["last_pose"] = b, here
                memory["last_target"] = target
                memory["last_cluster_xy"] = _cluster_points_near(cluster_cells, reach, b)
                explanation.update(
                    unsearched_xy=b,
                    observation_xy=point,
                    target_xy=target,
                    how=how if target == point else how + ", nudged to a reachable cell",
                )
                return view.action_for(*target), explanation
        if found is not None:
            # frontiers without a usable colour-sequence point: the nearest one's goal; when
            # the robot can drive to none, one it can drive to the way it came
            clusters = [found[i] for i in range(len(found))]

            def usable(c: FrontierCluster) -> bool:
                return (
                    c.goal_xy is not None
                    and math.dist(here, c.goal_xy) >= 0.05
                    and not near_any(c.goal_xy, memory["blacklist"], self.blacklist_radius_m)
                    and not near_failed(c.goal_xy)
                )

            def nearest_goals(cs: list[FrontierCluster]) -> list[tuple[float, float]]:
                return [
                    g
                    for _, g in sorted(
                        (math.dist(here, c.goal_xy), c.goal_xy) for c in cs if usable(c)
                    )
                ]

            def take(
                g: tuple[float, float], back: bool, how: str = "a frontier"
            ) -> tuple[np.ndarray, dict[str, Any]]:
                memory["last_point"], memory["last_pose"] = g, here
                memory["last_target"] = g
                memory["last_cluster_xy"] = []
                how = "no usable unsearched point: " + how
                explanation.update(target_xy=g, how=how + (", the way back first" if back else ""))
                return view.action_for(*g), explanation

            goals = nearest_goals(clusters)
            drive = DriveCheck.from_reachability(
                reach, SpaceNeeds.of(self.params), view.heading_rad
            )
            for check in (drive, drive.with_came_from(came_from)) if came_from else (drive,):
                for g in goals[:8]:
                    if check(g):
                        return take(g, check is not drive)
            if came_from:
                # a pocket (its way in narrowed on the map): the goals seen from where the
                # robot stood before, which it drives back to first
                for earlier in goals_from_earlier_stops(
                    view.cells, view.frame, came_from, self.params, here=reach
                ):
                    for g in nearest_goals(earlier.clusters)[:8]:
                        if earlier.drivable(g):
                            return take(g, True)
            # last, a cluster whose goal the robot has not stood at, skipped or not: what the
            # env still counts as unsearched until the robot has looked from there
            # (``VISITED_RADIUS_M``), so the episode ends by "nothing reachable left"
            # (a target that showed nothing new does not rule it out: a move there that ended
            # short never stood there, and the env kept that cluster open while the agent
            # stayed, until the stall rule ended the episode)
            unvisited = sorted(
                (math.dist(here, c.goal_xy), c.goal_xy)
                for c in clusters
                if c.goal_xy is not None
                and not near_failed_target(c.goal_xy)
                and not near_any(c.goal_xy, memory.get("stood"), VISITED_RADIUS_M)
            )
            for _, g in unvisited[:8]:
                if drive(g):
                    return take(g, False, "a frontier not looked from")
        memory["last_point"], memory["last_pose"], memory["last_target"] = None, here, None
        explanation.update(target_xy=here, how="no usable unsearched point: stay")
        return view.action_for(*here), explanation


def _near_cells(
    shape: tuple[int, int], clusters: list[np.ndarray], pts: np.ndarray, radius_cells: float
) -> np.ndarray:
    """(N,) bool: which of the cells ``pts`` ((N, 2) ``(iy, ix)``) lie within the elliptic
    structuring element of ``2 ceil(radius_cells) + 1`` cells (cv2's) round a cell of a
    cluster (each (K, 2)) of a window of ``shape``: the dilation of the clusters' cells,
    made only in the box that holds them (the rest of the window stays clear)."""
    if not clusters or not any(len(c) for c in clusters):
        return np.zeros(len(pts), bool)
    r = int(math.ceil(radius_cells))
    k = 2 * r + 1
    cells = np.concatenate(clusters)
    y0, x0 = max(int(cells[:, 0].min()) - r, 0), max(int(cells[:, 1].min()) - r, 0)
    y1 = min(int(cells[:, 0].max()) + r + 1, shape[0])
    x1 = min(int(cells[:, 1].max()) + r + 1, shape[1])
    near = np.zeros((y1 - y0, x1 - x0), np.uint8)
    near[cells[:, 0] - y0, cells[:, 1] - x0] = 1
    near = cv2.dilate(near, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k))) > 0
    py, px = pts[:, 0] - y0, pts[:, 1] - x0
    inside = (py >= 0) & (py < y1 - y0) & (px >= 0) & (px < x1 - x0)
    out = np.zeros(len(pts), bool)
    out[inside] = near[py[inside], px[inside]]
    return out


def _cluster_points_near(
    clusters: list[np.ndarray],
    reach: Reachability,
    b_xy: tuple[float, float],
    spacing_cells: int = 4,
) -> list[tuple[float, float]]:
    """Every ``spacing_cells``-th cell (map frame) of the frontier cluster nearest ``b_xy``,
    if one lies within 0.3 m of it: what to skip with it when looking there showed nothing.
    ``clusters``: each cluster's (K, 2) cells in ``reach``'s window."""
    sizes = [len(c) for c in clusters]
    if not sum(sizes):
        return []
    cells = np.concatenate(clusters)
    xs, ys = reach.to_map(cells[:, 0], cells[:, 1])
    d = np.hypot(xs - b_xy[0], ys - b_xy[1])
    starts = np.cumsum([0, *sizes[:-1]])
    best, best_d = -1, 0.3
    for i, (a, n) in enumerate(zip(starts, sizes, strict=True)):
        if n and float(d[a : a + n].min()) <= best_d:  # the last of equals, as before
            best, best_d = i, float(d[a : a + n].min())
    if best < 0:
        return []
    a = int(starts[best])
    xy = np.column_stack([xs[a : a + sizes[best]], ys[a : a + sizes[best]]])
    return [(float(x), float(y)) for x, y in xy[::spacing_cells]]
