"""Frontiers: where searched space meets unsearched space. One definition, used by the env's
"nothing reachable left" ending and by every agent.

* **Frontier cell**: a known-free cell with an unknown 4-neighbour and no occupied
  8-neighbour. Unseen specks inside free space (diverging beams leave them far from the
  scanner) are filled first; a free cell touching an occupied one belongs to that wall's band
  (:func:`seal_walls`: the holes grazing beams leave in walls lead nowhere), and the inside of
  an obstacle (an enclosed unknown region whose border is at least half black and open to
  free space along fewer than 10 cells, which nobody can see) does not count as unknown; the
  shadow a table casts on the wall behind it is open along its edges and counts.
* **Cluster**: 8-connected frontier cells; clusters shorter than ``min_cluster_m`` (cells x
  resolution: a corner's shadow, a gap between wall pixels) are ignored, and so are gaps
  along a wall: clusters where more than 60 % of the unknown cells they touch lie within
  10 cm of an occupied cell (what grazing beams leave along a partly mapped wall, with
  nothing to see behind it; an open door's unknown side is mostly far from its jambs).
* **Goal** of a cluster: where the robot goes to look at it. The frontier cell nearest the
  cluster's centroid, moved to the nearest cell the robot can reach and stand on
  (:class:`~reflex_gym.mapping.reachability.Reachability`) within ``approach_m``, if no
  occupied cell lies between them (a cell behind a wall does not look at the frontier;
  else the nearest that sees it over known free cells); when there is none near that cell,
  the same for the cluster's cell nearest a reachable one within ``approach_m``; when there
  is none either, a view point: the reachable cell nearest the frontier cell within
  ``view_m`` (4 m) that sees it over known free cells (a doorway seen only in part, an
  opening the robot cannot pass yet: the robot goes there and looks); when there is no view
  point, a drive-in goal: a cell without room to turn, at most ``drive_in_m`` (1 m) along a
  clear straight drive from a reachable cell, near the cluster or in sight of it (a doorway
  into a room seen only as a wedge, the mouth of an aisle: the robot drives in, scans and
  backs out the way it came, :data:`reflex_gym.motion.paths.ESCAPE_M`), offered wherever
  the robot stands in the part of the map it can drive in, also where it cannot turn. A
  cluster without a goal cannot be searched from where the robot can go.
* **Nothing reachable left**: no cluster has a goal (:func:`reachable_frontier_exists`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field

import cv2
import numba
import numpy as np

from reflex_gym.geometry import GridFrame
from reflex_gym.mapping.clearance import fill_specks
from reflex_gym.mapping.distance import chamfer_distance_cells, exact_distance_cells
from reflex_gym.mapping.grid_search import line_avoids, strip_is_clear, view_cell
from reflex_gym.mapping.occupancy import FREE, OCCUPIED, UNKNOWN
from reflex_gym.mapping.reachability import Reachability
from reflex_gym.robot import RobotParameters

__all__ = [
    "DEFAULT_APPROACH_M",
    "DEFAULT_DRIVE_IN_M",
    "DEFAULT_MIN_CLUSTER_M",
    "DEFAULT_VIEW_M",
    "FrontierAnalysis",
    "FrontierCluster",
    "frontier_clusters",
    "frontier_mask",
    "open_cluster_exists",
    "reachable_frontier_exists",
    "seal_walls",
    "with_ground_distances",
    "without_obstacle_interiors",
]

#: clusters shorter than this are ignored (explore_lite's ``min_frontier_size``), metres
DEFAULT_MIN_CLUSTER_M = 0.5
#: how far from its frontier a cluster's goal may lie, metres
DEFAULT_APPROACH_M = 1.0
#: how far a view point may lie from the frontier it looks at, metres
DEFAULT_VIEW_M = 4.0
#: how far a drive-in view point may lie from the nearest place where the robot can turn,
#: along the straight drive there (it backs out the same way: within
#: :data:`reflex_gym.motion.paths.ESCAPE_M`), metres
DEFAULT_DRIVE_IN_M = 1.0
#: how many drive-in candidates are checked per cluster, nearest the frontier first
_DRIVE_IN_TRIES = 4
#: a cluster is a gap along a wall when more than this share of the unknown cells it touches
#: lie within 10 cm of an occupied cell
WALL_GAP_FRACTION = 0.6
#: an enclosed unknown region open to free space along this many cells (0.5 m at 5 cm, the
#: shortest cluster) is unexplored space, not an obstacle's inside, however black the rest
#: of its border is (the shadow of a table on the wall behind it)
OPEN_BORDER_CELLS = 10


def without_obstacle_interiors(
    unknown: np.ndarray,
    occupied: np.ndarray,
    min_open_cells: int = OPEN_BORDER_CELLS,
    near_occupied: np.ndarray | None = None,
) -> np.ndarray:
    """``unknown`` without the enclosed unknown regions whose border is at least half black
    and open in fewer than ``min_open_cells`` cells: the inside of an obstacle, which no one
    can see, and whose faces grazing beams leave with holes. An open border cell is a free
    cell without an occupied 8-neighbour (a hole in a face is next to the face's black cells;
    the edge of a shadow cast by a table onto a wall is not). Regions reaching the array's
    edge lead outside and are kept. ``near_occupied``: the occupied cells and their
    8-neighbours, if the caller has them (:func:`_near_occupied`)."""
    u8 = unknown.astype(np.uint8)
    n, labels = cv2.connectedComponents(u8, connectivity=8)
    if n <= 1:
        return unknown
    near_black = _near_occupied(occupied) if near_occupied is None else near_occupied
    out = np.array(unknown, dtype=np.bool_)
    _drop_interiors_kernel(
        labels, n, np.ascontiguousarray(occupied, dtype=np.bool_),
        np.ascontiguousarray(near_black, dtype=np.bool_), int(min_open_cells), out,
    )  # fmt: skip
    return out


@numba.njit(cache=True, nogil=True)
def _drop_interiors_kernel(labels, n, occupied, near_black, min_open_cells, out):
    """:func:`without_obstacle_interiors` after the labelling: each known cell with an
    unknown 8-neighbour counts for the region of the largest label among its 3 x 3
    neighbours (inside the array) as border, black border, open border; then the cells of
    the regions found to be interiors are cleared in ``out`` (the unknown cells on entry),
    each only in the box of its own cells. The
    3 x 3 maximum is taken separably, along each row first, in a ring of three rows (a whole
    array of row maxima would be a 40 m map's 2.5 MB written and read again)."""
    h, w = labels.shape
    total = np.zeros(n, np.int64)
    black = np.zeros(n, np.int64)
    n_open = np.zeros(n, np.int64)
    box = np.empty((n, 4), np.int64)  # rows min/max, columns min/max of each region
    for k in range(n):
        box[k, 0] = h
        box[k, 1] = -1
        box[k, 2] = w
        box[k, 3] = -1
    # ring[(r + 1) % 3]: the row maxima of row r (rows -1 and h: zeros)
    ring = np.zeros((3, w), labels.dtype)
    if h > 0:
        _row_max(labels, 0, ring[1])
    for y in range(h):
        below = ring[y % 3]
        here = ring[(y + 1) % 3]
        above = ring[(y + 2) % 3]
        if y + 1 < h:
            _row_max(labels, y + 1, above)
        else:
            above[:] = 0
        for x in range(w):
            k = labels[y, x]
            if k != 0:  # unknown itself: its region's box
                box[k, 0] = min(box[k, 0], y)
                box[k, 1] = max(box[k, 1], y)
                box[k, 2] = min(box[k, 2], x)
                box[k, 3] = max(box[k, 3], x)
                continue
            m = max(below[x], here[x], above[x])
            if m == 0:
                continue  # no unknown region round it
            total[m] += 1
            if occupied[y, x]:
                black[m] += 1
            if not near_black[y, x]:
                n_open[m] += 1
    interior = np.zeros(n, np.bool_)
    for k in range(1, n):
        interior[k] = total[k] > 0 and black[k] >= 0.5 * total[k] and n_open[k] < min_open_cells
    for x in range(w):  # regions reaching the window's edge lead outside
        interior[labels[0, x]] = False
        interior[labels[h - 1, x]] = False
    for y in range(h):
        interior[labels[y, 0]] = False
        interior[labels[y, w - 1]] = False
    for k in range(1, n):
        if interior[k]:
            for y in range(box[k, 0], box[k, 1] + 1):
                for x in range(box[k, 2], box[k, 3] + 1):
                    if labels[y, x] == k:
                        out[y, x] = False


@numba.njit(cache=True, nogil=True, inline="always")
def _row_max(labels, y, dst):
    """``dst[x]``: the largest of ``labels[y, x - 1 : x + 2]`` (inside the row)."""
    w = labels.shape[1]
    for x in range(w):
        m = labels[y, x]
        if x > 0 and labels[y, x - 1] > m:
            m = labels[y, x - 1]
        if x + 1 < w and labels[y, x + 1] > m:
            m = labels[y, x + 1]
        dst[x] = m


def _near_occupied(occupied: np.ndarray) -> np.ndarray:
    """The occupied cells and their 8-neighbours."""
    return cv2.dilate(occupied.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0


def seal_walls(cells: np.ndarray) -> np.ndarray:
    """A copy of ``cells`` where white pixels with a black 8-neighbour are black."""
    out = cells.copy()
    out[_near_occupied(cells == OCCUPIED) & (cells == FREE)] = OCCUPIED
    return out


def _frontier_parts(cells: np.ndarray, specks_filled: bool) -> tuple[np.ndarray, np.ndarray]:
    """(frontier cells, the unknown cells that count) of a map (module docstring)."""
    filled = cells if specks_filled else fill_specks(cells)
    occupied = filled == OCCUPIED
    near_black = _near_occupied(occupied)
    unknown = without_obstacle_interiors(filled == UNKNOWN, occupied, near_occupied=near_black)
    # a free cell touching a wall is part of the wall's band (seal_walls): the holes grazing
    # beams leave in a wall lead to nothing anyone can see (the reference planner seals them
    # the same way)
    return _frontier_kernel(filled, near_black, unknown), unknown


def frontier_mask(cells: np.ndarray, specks_filled: bool = False) -> np.ndarray:
    """(H, W) bool: the frontier cells of a map in the three values (module docstring).
    ``specks_filled``: the map's specks are filled already. Cells outside the array count as
    known."""
    return _frontier_parts(cells, specks_filled)[0]


@numba.njit(cache=True, nogil=True)
def _frontier_kernel(filled, near_black, unknown):
    """(H, W) bool: the FREE cells of ``filled`` not in ``near_black`` with a 4-neighbour in
    ``unknown`` (inside the array), in one pass (NumPy's masks and shifted copies of a 40 m
    window are seven passes)."""
    h, w = filled.shape
    out = np.zeros((h, w), np.bool_)
    for y in range(h):
        for x in range(w):
            if filled[y, x] != 255 or near_black[y, x]:
                continue
            if (
                (y > 0 and unknown[y - 1, x])
                or (y + 1 < h and unknown[y + 1, x])
                or (x > 0 and unknown[y, x - 1])
                or (x + 1 < w and unknown[y, x + 1])
            ):
                out[y, x] = True
    return out


@dataclass(frozen=True)
class FrontierCluster:
    """One frontier cluster (module docstring); points in the map frame, metres.

    Attributes:
        size_m: its length, cells x resolution.
        centroid_xy: the centroid of its cells.
        frontier_xy: its cell nearest the centroid.
        goal_xy: where the robot looks at it from, or ``None`` when it cannot.
        distance_m: the ground distance from the robot to the goal (``inf`` without a goal,
            or when not computed).
        cells: (K, 2) ``(iy, ix)`` of its cells in the :class:`Reachability`'s window.
    """

    size_m: float
    centroid_xy: tuple[float, float]
    frontier_xy: tuple[float, float]
    goal_xy: tuple[float, float] | None
    distance_m: float
    cells: np.ndarray = field(default_factory=lambda: np.zeros((0, 2), np.int64), compare=False)


@dataclass(frozen=True)
class FrontierAnalysis:
    """The reachability of a map and its frontier clusters from the robot's pose, as the env
    computes them for its ending (:meth:`reflex_gym.envs.explore.ExploreEnv.frontier_analysis`).

    Attributes:
        robot_xy: where the robot stood, map frame, metres.
        reach: the reachability (with the robot system's clearance; the same answers as
            one computed from the observation).
        clusters: the frontier clusters with their goals, without ground distances (a
            :class:`LazyFrontierClusters`, or a list: a cluster's goal is found when asked).

    :meth:`usable_for` says whether it holds for an observation of the same map.
    """

    robot_xy: tuple[float, float]
    reach: Reachability
    clusters: Sequence[FrontierCluster] | LazyFrontierClusters

    def usable_for(
        self, frame: GridFrame, robot_xy: tuple[float, float], params: RobotParameters
    ) -> bool:
        """Does it hold for an observation of the same map at ``frame`` with the robot at
        ``robot_xy`` (map frame, metres; an observation's pose is rounded to float32) and
        ``params``: the same frame and robot, the robot in the same cell? Then
        ``reach.at(robot_xy)`` and :attr:`clusters` are what that observation gives
        (every answer depends on the robot's cell, not on where in it the robot stands)."""
        f = self.reach.frame
        return (
            f == frame
            and self.reach.params == params
            and f.cell_of(*self.robot_xy) == frame.cell_of(*robot_xy)
        )


def with_ground_distances(
    reach: Reachability, clusters: Sequence[FrontierCluster]
) -> list[FrontierCluster]:
    """``clusters`` (of ``reach``'s map, from the same robot cell) with each goal's ground
    distance from the robot: what :func:`frontier_clusters` gives with ``ground_distance``."""
    geo = reach.geodesic_m()
    return [
        dataclasses.replace(c, distance_m=_goal_distance(reach, geo, c.goal_xy)) for c in clusters
    ]


def _goal_distance(
    reach: Reachability, geo: np.ndarray | None, goal: tuple[float, float] | None
) -> float:
    """The ground distance (m) of a goal in ``geo`` (:meth:`Reachability.geodesic_m`);
    ``inf`` without a goal or distances."""
    if goal is None or geo is None:
        return math.inf
    gy, gx = reach.to_local(*goal)
    return float(geo[gy, gx])


def frontier_clusters(
    reach: Reachability,
    *,
    min_cluster_m: float = DEFAULT_MIN_CLUSTER_M,
    approach_m: float = DEFAULT_APPROACH_M,
    ground_distance: bool = True,
    view_m: float = DEFAULT_VIEW_M,
    drive_in_m: float = DEFAULT_DRIVE_IN_M,
) -> list[FrontierCluster]:
    """The frontier clusters of ``reach``'s map with their goals (module docstring).
    ``ground_distance``: also compute each goal's ground distance from the robot (a search
    over the whole window; skip it when only the goals matter). ``drive_in_m``: how far
    past the last place to turn a drive-in view point may lie (0: none)."""
    found = LazyFrontierClusters(
        reach, min_cluster_m=min_cluster_m, approach_m=approach_m, view_m=view_m,
        drive_in_m=drive_in_m,
    )  # fmt: skip
    clusters = [found[i] for i in range(len(found))]
    return with_ground_distances(reach, clusters) if ground_distance else clusters


class LazyFrontierClusters:
    """:func:`frontier_clusters` (without ground distances) with each cluster's goal found
    when the cluster is first asked for: the clusters, their cells and sizes come at once,
    and a planner that needs only the cheapest goals asks for the clusters whose goals can
    be cheap (:meth:`distance_bounds_m`), not for all of them (finding a goal away from a
    cluster's middle, a view point or a drive-in point, is most of the work on a big
    floor). ``found[i]`` is the ``i``-th cluster of :func:`frontier_clusters`, the same
    whichever are asked for and in what order.

    Args:
        reach: the map's reachability.
        min_cluster_m, approach_m, view_m, drive_in_m: :func:`frontier_clusters`'.
    """

    def __init__(
        self,
        reach: Reachability,
        *,
        min_cluster_m: float = DEFAULT_MIN_CLUSTER_M,
        approach_m: float = DEFAULT_APPROACH_M,
        view_m: float = DEFAULT_VIEW_M,
        drive_in_m: float = DEFAULT_DRIVE_IN_M,
    ) -> None:
        self.reach = reach
        self.approach_m = float(approach_m)
        self.view_m = float(view_m)
        self.drive_in_m = float(drive_in_m)
        res = reach.frame.resolution_m
        w = reach.cells.shape[1]
        frontier, unknown = _frontier_parts(reach.cells, reach.specks_filled)
        n, labels = cv2.connectedComponents(frontier.astype(np.uint8), connectivity=8)
        # every cluster's cells (row-major, grouped by label), its size, box and centroid,
        # from the frontier cells alone
        members, first, self._boxes, self._centroids = _cluster_members_of(frontier, labels, n)
        self._first = first
        self._free_known: np.ndarray | None = None
        # the unknown cells each cluster touches, and how many of them lie by a wall (within
        # 10 cm of an occupied cell: behind a wall's band, not an opening)
        n_touched, n_by_wall = _touched_kernel(members, first, unknown, reach.cells, w)
        self._members = members
        self._ys, self._xs = np.divmod(members, w)
        self._cells = np.column_stack([self._ys, self._xs])
        kept = []
        for k in range(1, n):
            if float(first[k + 1] - first[k]) * res < min_cluster_m:
                continue
            # a gap along a wall: most of the unknown cells the cluster touches lie by a wall
            if n_touched[k] and n_by_wall[k] > WALL_GAP_FRACTION * n_touched[k]:
                continue
            kept.append(k)
        self._kept = kept
        self._done: dict[int, FrontierCluster] = {}

    def __len__(self) -> int:
        return len(self._kept)

    def __iter__(self) -> Iterator[FrontierCluster]:
        """Every cluster in order, each with its goal (all of them looked for)."""
        return (self[i] for i in range(len(self)))

    def __getitem__(self, i: int) -> FrontierCluster:
        """The ``i``-th cluster with its goal (found now, or kept from the first time)."""
        if not 0 <= i < len(self._kept):
            raise IndexError(f"cluster {i} of {len(self._kept)}")
        c = self._done.get(i)
        if c is None:
            c = self._done[i] = self._cluster(self._kept[i])
        return c

    def cells(self, i: int) -> np.ndarray:
        """(K, 2) ``(iy, ix)`` of the ``i``-th cluster's cells in the window (its goal is
        not looked for)."""
        k = self._kept[i]
        return self._cells[int(self._first[k]) : int(self._first[k + 1])]

    def sizes_m(self) -> np.ndarray:
        """(N,) float: each cluster's size (its cells x the cell size), metres."""
        res = self.reach.frame.resolution_m
        first = self._first
        return np.array([float(first[k + 1] - first[k]) * res for k in self._kept])

    @property
    def goal_reach_m(self) -> float:
        """How far from the nearest of its cluster's cells a goal may lie, metres (the
        view distance, or the approach distance when that is more)."""
        return max(self.approach_m, self.view_m)

    def distance_bounds_m(self, x_m: float, y_m: float) -> np.ndarray:
        """(N,) float: for each cluster, a lower bound of the straight distance between
        the cell holding ``(x_m, y_m)`` (map frame) and its goal, centre to centre, metres:
        the distance to its nearest cell less :attr:`goal_reach_m` and a cell, at least 0.
        A ground distance from that cell is at least the straight one."""
        reach = self.reach
        ly, lx = reach.to_local(x_m, y_m)
        res = reach.frame.resolution_m
        near = _nearest_member_cells(self._members, self._first, np.array(self._kept, np.int64),
                                     reach.cells.shape[1], ly, lx)  # fmt: skip
        return np.maximum(near - self.goal_reach_m / res - 1.0, 0.0) * res

    def _cluster(self, k: int) -> FrontierCluster:
        """Cluster ``k`` (a label) with its goal (module docstring)."""
        reach = self.reach
        res = reach.frame.resolution_m
        h, w = reach.cells.shape
        approach_m, view_m, drive_in_m = self.approach_m, self.view_m, self.drive_in_m
        first = self._first
        size_m = float(first[k + 1] - first[k]) * res
        a, b = int(first[k]), int(first[k + 1])
        ys, xs = self._ys[a:b], self._xs[a:b]
        cx, cy = self._centroids[k]
        j = int(np.argmin((xs - cx) ** 2 + (ys - cy) ** 2))
        fx, fy = reach.to_map(int(ys[j]), int(xs[j]))
        goal = _goal_in_sight(reach, ys[j], xs[j], approach_m)
        if goal is None:
            y0, y1, x0, x1 = (int(v) for v in self._boxes[k])
            # not near the cluster's middle: from anywhere along it
            # the distance of each of its cells to the nearest reachable one, in a box round
            # it reaching approach_m further: a reachable cell that near lies in the box
            pad = int(math.ceil(approach_m / res)) + 2 if math.isfinite(approach_m) else h + w
            by0, bx0 = max(y0 - pad, 0), max(x0 - pad, 0)
            box = (~reach.reachable[by0 : y1 + pad, bx0 : x1 + pad]).astype(np.uint8)
            d = np.full(len(ys), np.inf)
            if not box.all():
                near = exact_distance_cells(box) * res
                d = near[ys - by0, xs - bx0]
            i = int(np.argmin(d))
            if d[i] <= approach_m:
                goal = _goal_in_sight(reach, ys[i], xs[i], approach_m)
        if goal is None and view_m > approach_m:
            # a view point: somewhere the robot can stand that sees the frontier's middle
            # over known free cells (a partly seen doorway, an opening it cannot pass yet)
            if self._free_known is None:
                self._free_known = reach.cells == FREE
            free_known = self._free_known
            vy, vx = view_cell(free_known, reach.reachable, ys[j], xs[j], view_m / res)
            if vy >= 0:
                goal = reach.to_map(vy, vx)
            elif drive_in_m > 0.0:
                # wherever the robot stands, also where it cannot turn (by a wall, in a
                # doorway it drove into): a drive-in goal lies by definition within a
                # straight drive of a place to turn, so one never leads deeper into a
                # passage, and whether the robot gets there from here is the drive check's
                # to say. (Offered only where it could turn, the goals vanished whenever the
                # robot stood where it could not, and with them the env's last open
                # clusters: it ended "nothing reachable left" with 5 % of a floor's aisles
                # unseen.) A robot off the window has no reachable cells, hence none.
                goal = _drive_in_goal(reach, free_known, ys, xs, j, approach_m, view_m, drive_in_m)
        return FrontierCluster(
            size_m, reach.to_map(cy, cx), (fx, fy), goal, math.inf, self._cells[a:b]
        )


def cheapest_goals(
    reach: Reachability,
    clusters: Sequence[FrontierCluster] | LazyFrontierClusters,
    count: int,
    distance_weight: float,
    gain_weight: float,
    keep: Callable[[FrontierCluster], bool],
    bounds: np.ndarray | None = None,
) -> Iterator[tuple[float, float, FrontierCluster]]:
    """``(cost, ground distance m, cluster)`` of the ``count`` cheapest clusters that
    ``keep`` keeps (it sees only clusters with a goal) whose goal the robot reaches, cheapest
    first (ties: the earlier cluster); the cost is ``distance_weight * ground distance -
    gain_weight * size``. The ground-distance search (:meth:`Reachability.ground_search`)
    grows only as far as the next cheapest needs: every goal not reached yet costs at least
    ``distance_weight * radius - gain_weight * its size``. ``bounds``: for each cluster, the
    least its goal can cost (:func:`cost_bounds`); a cluster's goal is looked at
    (``clusters[i]``, which finds a :class:`LazyFrontierClusters` goal) only once no
    cluster looked at can be cheaper. The same clusters in the same order as with every
    goal looked at first and every ground distance known."""
    res = reach.frame.resolution_m
    search = reach.ground_search()
    n = len(clusters)
    if bounds is None:
        bounds = np.full(n, -math.inf)
    pending = [int(i) for i in np.argsort(bounds, kind="stable")]
    looked = 0  # pending[:looked] have been looked at
    sizes: dict[int, float] = {}
    waiting: dict[int, tuple[int, int]] = {}  # kept goals whose distance is not final yet
    ready: list[tuple[float, int, float]] = []  # (cost, index, distance m)
    given = 0
    step_cells = 2.0 / res
    while given < count:
        for i in sorted(waiting):
            if search.settled[waiting[i]]:
                d = float(search.cost_cells[waiting.pop(i)] * res)
                ready.append((distance_weight * d - gain_weight * sizes[i], i, d))
        radius_cells = search.frontier_cells
        if math.isinf(radius_cells):
            waiting.clear()  # the rest cannot be reached
        biggest = max((sizes[i] for i in waiting), default=0.0)
        wait_bound = (
            distance_weight * radius_cells * res - gain_weight * biggest if waiting else math.inf
        )
        next_bound = float(bounds[pending[looked]]) if looked < n else math.inf
        ready.sort()
        if ready and (
            ready[0][0] < min(wait_bound, next_bound) - 1e-9 or (not waiting and looked == n)
        ):
            cost, i, d = ready.pop(0)
            given += 1
            yield cost, d, clusters[i]
            continue
        if not waiting and looked == n:
            return
        if next_bound <= wait_bound:  # the next cluster that could be cheapest
            i = pending[looked]
            looked += 1
            c = clusters[i]
            if c.goal_xy is not None and keep(c):
                sizes[i] = c.size_m
                waiting[i] = reach.to_local(*c.goal_xy)
            continue
        if distance_weight <= 0:
            search.expand()
            continue
        # far enough that the cheapest waiting goal would be known, or a step further
        further = radius_cells + step_cells
        if ready:
            want = (ready[0][0] + gain_weight * biggest) / distance_weight / res
            further = max(want + 1.0, further)
        search.expand(further)


def cost_bounds(
    reach: Reachability,
    found: LazyFrontierClusters,
    distance_weight: float,
    gain_weight: float,
) -> np.ndarray:
    """For each cluster of ``found``, the least ``distance_weight * ground distance -
    gain_weight * size`` its goal can cost from where the robot stands in ``reach``: a
    ground distance is at least the straight one
    (:meth:`LazyFrontierClusters.distance_bounds_m`)."""
    return (
        distance_weight * found.distance_bounds_m(*reach.robot_xy) - gain_weight * found.sizes_m()
    )


def goals_nearest(
    found: Sequence[FrontierCluster] | LazyFrontierClusters,
    xy: tuple[float, float],
    keep: Callable[[FrontierCluster], bool],
) -> Iterator[FrontierCluster]:
    """The clusters of ``found`` that ``keep`` keeps (it sees only clusters with a goal),
    nearest goal to ``xy`` first (straight distance, map frame; ties: the earlier cluster).
    From a :class:`LazyFrontierClusters`, a cluster's goal is found only once no cluster
    nearer could be waiting (:meth:`LazyFrontierClusters.distance_bounds_m`): a caller
    that takes the first few finds few goals."""
    n = len(found)
    bounds = (
        found.distance_bounds_m(*xy) if isinstance(found, LazyFrontierClusters) else np.zeros(n)
    )
    pending = [int(i) for i in np.argsort(bounds, kind="stable")]
    looked = 0
    ready: list[tuple[float, int]] = []
    while True:
        next_bound = float(bounds[pending[looked]]) if looked < n else math.inf
        ready.sort()
        if ready and (ready[0][0] < next_bound - 1e-9 or looked == n):
            yield found[ready.pop(0)[1]]
            continue
        if looked == n:
            return
        i = pending[looked]
        looked += 1
        c = found[i]
        if c.goal_xy is not None and keep(c):
            ready.append((math.hypot(c.goal_xy[0] - xy[0], c.goal_xy[1] - xy[1]), i))


@numba.njit(cache=True, nogil=True)
def _nearest_member_cells(members, first, kept, w, ly, lx):
    """For each label in ``kept``: the distance (cells, centre to centre) from cell
    ``(ly, lx)`` to its nearest member (:func:`_cluster_members`' ``members``, ``first``)."""
    out = np.empty(len(kept))
    for i in range(len(kept)):
        k = kept[i]
        best = np.inf
        for q in range(first[k], first[k + 1]):
            y = members[q] // w
            x = members[q] - y * w
            d = float((y - ly) * (y - ly) + (x - lx) * (x - lx))
            if d < best:
                best = d
        out[i] = math.sqrt(best)
    return out


def _goal_in_sight(
    reach: Reachability, fy: int, fx: int, within_m: float
) -> tuple[float, float] | None:
    """The reachable cell nearest the local cell ``(fy, fx)`` within ``within_m`` with no
    occupied cell between them (a goal on the far side of a wall does not look at the
    frontier). Map frame; ``None``: none."""
    goal = reach.nearest_target(*reach.to_map(fy, fx), within_m)
    if goal is None:
        return None
    gy, gx = reach.to_local(*goal)
    if line_avoids(reach.cells, OCCUPIED, gy, gx, int(fy), int(fx)):
        return goal
    if not math.isfinite(within_m):
        return None
    res = reach.frame.resolution_m
    r = int(math.ceil(within_m / res)) + 1
    h, w = reach.cells.shape
    y0, x0 = max(int(fy) - r, 0), max(int(fx) - r, 0)
    box = (slice(y0, min(int(fy) + r + 1, h)), slice(x0, min(int(fx) + r + 1, w)))
    vy, vx = view_cell(
        np.ascontiguousarray(reach.cells[box] != OCCUPIED),
        np.ascontiguousarray(reach.reachable[box]),
        int(fy) - y0,
        int(fx) - x0,
        within_m / res,
    )
    return None if vy < 0 else reach.to_map(vy + y0, vx + x0)


def _drive_in_goal(
    reach: Reachability,
    free_known: np.ndarray,
    ys: np.ndarray,
    xs: np.ndarray,
    j: int,
    approach_m: float,
    view_m: float,
    drive_in_m: float,
) -> tuple[float, float] | None:
    """A drive-in goal of the cluster with cells ``(ys, xs)`` (local; ``j`` the one nearest
    its centroid), map frame: a free cell without room to turn that the robot's centre can
    reach (:attr:`Reachability.connected`), within ``drive_in_m`` of a reachable cell from
    which the straight drive to it, the body's front included, is clear (the robot drives
    in, scans and backs out the same way): a doorway into a room seen only as a wedge, the
    mouth of an aisle. The one nearest any of the cluster's cells within ``approach_m``,
    with no occupied cell between them; else the one nearest the middle cell that sees it
    over known free cells within ``view_m``. ``None``: none."""
    res = reach.frame.resolution_m
    h, w = reach.cells.shape
    reach_r = max(approach_m, view_m)
    pad = int(math.ceil(reach_r / res)) + int(math.ceil(drive_in_m / res)) + 2
    y0, y1 = max(int(ys.min()) - pad, 0), min(int(ys.max()) + pad + 1, h)
    x0, x1 = max(int(xs.min()) - pad, 0), min(int(xs.max()) + pad + 1, w)
    reach_box = reach.reachable[y0:y1, x0:x1]
    if not reach_box.any():
        return None
    k = int(math.ceil(drive_in_m / res))
    free_box = np.ascontiguousarray(free_known[y0:y1, x0:x1])
    # room for the drift of a straight drive that long: the strip to it is likely clear
    roomy = reach.clearance_m[y0:y1, x0:x1] >= reach.needs.drive_need_m(drive_in_m)
    allowed = roomy & reach.connected[y0:y1, x0:x1] & ~reach.turnable[y0:y1, x0:x1]
    allowed &= free_box
    if not allowed.any():
        return None  # (before the distance transform: most boxes have no such cell)
    to_turn = chamfer_distance_cells((~reach_box).astype(np.uint8)) * res
    allowed &= to_turn <= drive_in_m
    if not allowed.any():
        return None
    by, bx = ys - y0, xs - x0

    def drivable_in(vy: int, vx: int) -> bool:
        # a reachable cell within drive_in_m, nearest first, with a clear straight drive
        ty0, tx0 = max(vy - k, 0), max(vx - k, 0)
        ty, tx = np.nonzero(reach_box[ty0 : vy + k + 1, tx0 : vx + k + 1])
        ty, tx = ty + ty0, tx + tx0
        d2 = (ty - vy) ** 2 + (tx - vx) ** 2
        for i in np.argsort(d2, kind="stable")[:_DRIVE_IN_TRIES]:
            if d2[i] * res * res > drive_in_m * drive_in_m:
                return False
            if strip_is_clear(
                reach.clearance_m,
                (int(ty[i]) + y0, int(tx[i]) + x0),
                (vy + y0, vx + x0),
                reach.needs,
                res,
                front=True,
            ):
                return True
        return False

    # near the cluster: the allowed cell nearest one of its cells (those nearest an allowed
    # cell first) with no occupied cell between them
    clear_box = np.ascontiguousarray(reach.cells[y0:y1, x0:x1] != OCCUPIED)
    far = chamfer_distance_cells((~allowed).astype(np.uint8)) * res
    d = far[by, bx]
    for i in np.argsort(d, kind="stable")[:_DRIVE_IN_TRIES]:
        if d[i] > approach_m:
            break
        vy, vx = view_cell(clear_box, allowed, int(by[i]), int(bx[i]), approach_m / res)
        if vy < 0:
            continue
        if drivable_in(int(vy), int(vx)):
            return reach.to_map(int(vy) + y0, int(vx) + x0)
        allowed[vy, vx] = False
    # else somewhere in the doorway that sees the cluster's middle
    for _ in range(_DRIVE_IN_TRIES):
        vy, vx = view_cell(free_box, allowed, int(by[j]), int(bx[j]), view_m / res)
        if vy < 0:
            return None
        allowed[vy, vx] = False
        if drivable_in(int(vy), int(vx)):
            return reach.to_map(int(vy) + y0, int(vx) + x0)
    return None


def _cluster_members_of(
    mask: np.ndarray, labels: np.ndarray, n: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`_cluster_members` of the labels of the cells of ``mask`` (the labelled cells),
    from those cells alone instead of two passes over the whole window."""
    idx = np.flatnonzero(mask)
    return _members_kernel(idx, labels.ravel()[idx], n, labels.shape[0], labels.shape[1])


@numba.njit(cache=True, nogil=True)
def _members_kernel(idx, lab, n, h, w):
    """:func:`_cluster_members` from the flat indices ``idx`` (row-major) of the labelled
    cells and their labels ``lab``."""
    count = np.zeros(n + 1, np.int64)
    box = np.empty((n, 4), np.int64)
    sums = np.zeros((n, 2), np.float64)
    for k in range(n):
        box[k, 0] = h
        box[k, 1] = -1
        box[k, 2] = w
        box[k, 3] = -1
    for q in range(len(idx)):
        k = lab[q]
        y = idx[q] // w
        x = idx[q] - y * w
        count[k + 1] += 1
        sums[k, 0] += x
        sums[k, 1] += y
        box[k, 0] = min(box[k, 0], y)
        box[k, 1] = max(box[k, 1], y + 1)
        box[k, 2] = min(box[k, 2], x)
        box[k, 3] = max(box[k, 3], x + 1)
    first = np.zeros(n + 1, np.int64)
    for k in range(1, n):
        first[k + 1] = first[k] + count[k + 1]
    members = np.empty(first[n], np.int64)
    fill = first.copy()
    for q in range(len(idx)):
        k = lab[q]
        members[fill[k]] = idx[q]
        fill[k] += 1
    centroids = np.zeros((n, 2), np.float64)
    for k in range(1, n):
        a = first[k + 1] - first[k]
        if a > 0:
            centroids[k, 0] = sums[k, 0] / a
            centroids[k, 1] = sums[k, 1] / a
    return members, first, box, centroids


def _cluster_members(
    labels: np.ndarray, n: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The cells of labels ``1 .. n - 1`` of ``labels`` (H, W): ``members`` their flat indices
    grouped by label, row-major within each (label ``k``'s are ``members[first[k]:first[k +
    1]]``); ``box[k]`` its rows and columns, ``(row min, row max + 1, col min, col max + 1)``;
    ``centroids[k]`` its mean ``(x, y)`` (cv2's ``connectedComponentsWithStats`` statistics:
    integer sums, exact, divided once)."""
    return _cluster_members_of(labels != 0, labels, n)


@numba.njit(cache=True, nogil=True)
def _touched_kernel(members, first, unknown, cells, w):
    """For every cluster ``k`` (cells ``members[first[k]:first[k + 1]]``, flat indices into
    a window ``w`` cells wide): how many ``unknown`` cells are 4-neighbours of it, and how
    many of those lie by a wall (an OCCUPIED cell of ``cells`` within 2 cells, the 5 x 5
    square round it inside the window: 10 cm at 5 cm)."""
    h = unknown.shape[0]
    n = first.shape[0] - 1
    n_touched = np.zeros(n, np.int64)
    n_by_wall = np.zeros(n, np.int64)
    for k in range(1, n):
        a, b = first[k], first[k + 1]
        # the unknown 4-neighbours of the cluster's cells, each counted once
        seen = np.empty(4 * (b - a), np.int64)
        m_seen = 0
        for q in range(a, b):
            y = members[q] // w
            x = members[q] - y * w
            for m in range(4):
                ny = y + (1 if m == 0 else (-1 if m == 1 else 0))
                nx = x + (1 if m == 2 else (-1 if m == 3 else 0))
                if ny < 0 or ny >= h or nx < 0 or nx >= w or not unknown[ny, nx]:
                    continue
                seen[m_seen] = ny * w + nx
                m_seen += 1
        touched = np.unique(seen[:m_seen])
        n_touched[k] = len(touched)
        for c in touched:
            cy = c // w
            cx = c - cy * w
            near = False
            for yy in range(max(cy - 2, 0), min(cy + 3, h)):
                for xx in range(max(cx - 2, 0), min(cx + 3, w)):
                    if cells[yy, xx] == OCCUPIED:
                        near = True
                        break
                if near:
                    break
            if near:
                n_by_wall[k] += 1
    return n_touched, n_by_wall


def reachable_frontier_exists(
    reach: Reachability,
    *,
    min_cluster_m: float = DEFAULT_MIN_CLUSTER_M,
    approach_m: float = DEFAULT_APPROACH_M,
    failed_xy: Sequence[tuple[float, float]] = (),
    failed_radius_m: float = 1.0,
    drivable: Callable[[tuple[float, float]], bool] | None = None,
    visited_xy: Sequence[tuple[float, float]] = (),
    visited_radius_m: float = 0.25,
) -> bool:
    """Is any unsearched area left that the robot can search: a frontier cluster with a goal
    (module docstring)? Clusters whose goal or middle lies within ``failed_radius_m`` of a
    point in ``failed_xy`` (targets the robot was sent to and did not get any nearer: no
    path, no room to turn) do not count, nor, with ``drivable``, clusters whose goal it says
    the robot cannot drive to (:class:`reflex_gym.motion.paths.DriveCheck`), nor clusters
    whose goal lies within ``visited_radius_m`` of a point in ``visited_xy`` (where the robot
    stopped and scanned: a frontier still there is not seen from its own goal). The env ends
    an episode with "no reachable unsearched area left" when nothing is left."""
    clusters = LazyFrontierClusters(reach, min_cluster_m=min_cluster_m, approach_m=approach_m)
    return open_cluster_exists(
        clusters,
        failed_xy=failed_xy,
        failed_radius_m=failed_radius_m,
        drivable=drivable,
        visited_xy=visited_xy,
        visited_radius_m=visited_radius_m,
    )


def open_cluster_exists(
    clusters: Sequence[FrontierCluster] | LazyFrontierClusters,
    *,
    failed_xy: Sequence[tuple[float, float]] = (),
    failed_radius_m: float = 1.0,
    drivable: Callable[[tuple[float, float]], bool] | None = None,
    visited_xy: Sequence[tuple[float, float]] = (),
    visited_radius_m: float = 0.25,
    nearest_first_to: tuple[float, float] | None = None,
) -> bool:
    """:func:`reachable_frontier_exists` on clusters computed already (the same map and
    robot position, other failed or visited points). ``nearest_first_to`` (map frame,
    metres; where ``drivable`` searches from): ask ``drivable`` about the goals nearest it
    first. The answer is the same; a route to a near goal is a short search, and one to a
    goal across a 40 m floor cost up to 60 ms. From a :class:`LazyFrontierClusters`, goals
    are found only until the answer is known."""
    ordered: Iterable[FrontierCluster] = (
        clusters
        if nearest_first_to is None
        else goals_nearest(clusters, nearest_first_to, lambda c: True)
    )
    for c in ordered:
        if c.goal_xy is None:
            continue
        if any(
            min(math.dist(c.goal_xy, f), math.dist(c.frontier_xy, f)) <= failed_radius_m
            for f in failed_xy
        ):
            continue
        if any(math.dist(c.goal_xy, v) <= visited_radius_m for v in visited_xy):
            continue
        if drivable is not None and not drivable(c.goal_xy):
            continue
        return True
    return False
