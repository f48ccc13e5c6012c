"""Frontier goals seen from where the robot stood before: the way out of a pocket.

A robot can drive into a place whose way in, once it stands inside and sees the shelf or the
chair beside the gap, is narrower on the map than any drive it would plan: the part of the
map connected to it (:attr:`~reflex_gym.mapping.reachability.Reachability.connected`) is then
the pocket, no frontier cluster has a goal it could reach from there, and "nothing reachable
left" would end an episode at half the floor. The robot system can still drive back along its
last moves (:meth:`reflex_gym.motion.mover.Mover.retrace_route`), so the goals that count are
also those reachable from the stops it would drive back to. :func:`goals_from_earlier_stops`
gives them, one stop at a time, for the env's ending and for the agents: one definition.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass

import numpy as np

from reflex_gym.geometry import GridFrame
from reflex_gym.mapping.frontiers import FrontierCluster, frontier_clusters
from reflex_gym.mapping.reachability import Reachability
from reflex_gym.motion.paths import DriveCheck
from reflex_gym.robot import RobotParameters, SpaceNeeds

__all__ = ["STOP_SNAP_M", "EarlierStop", "goals_from_earlier_stops"]

#: a stop without room to turn in its own cell stands for the nearest cell with room within
#: this, metres (a target at the edge of those cells is reached a few centimetres off)
STOP_SNAP_M = 0.10


@dataclass(frozen=True, eq=False)
class EarlierStop:
    """The map seen from a stop the robot can drive back to.

    Attributes:
        xy: the stop, map frame, metres.
        reach: the :class:`Reachability` from there.
        clusters: the frontier clusters with their goals as seen from there.
        drivable: which goals the robot system reaches from there (:class:`DriveCheck`, no
            heading: the robot has room to turn at the stop).
    """

    xy: tuple[float, float]
    reach: Reachability
    clusters: list[FrontierCluster]
    drivable: DriveCheck


def goals_from_earlier_stops(
    cells: np.ndarray,
    frame: GridFrame,
    stops: Sequence[tuple[float, float]],
    params: RobotParameters,
    *,
    here: Reachability | None = None,
    clusters_of: Callable[[Reachability], list[FrontierCluster]] | None = None,
) -> Iterator[EarlierStop]:
    """For each of ``stops`` (map frame, newest first: where the robot stood at its last
    moves) with room to turn, outside the part of the map connected to the robot
    (``here``'s :attr:`~Reachability.connected`, if given: from inside it, the goals are
    those the robot has already), the frontier clusters seen from there
    (``clusters_of(reach)``, by default :func:`frontier_clusters` without ground distances)
    and which goals it reaches; lazily, so a caller that finds a goal stops there. Stops
    within a cell of one already given are skipped. ``here`` must be the reachability of
    ``cells`` with specks filled, for ``params``' robot: the stops' are made from it
    (:meth:`Reachability.at`)."""
    needs = SpaceNeeds.of(params)
    done: list[tuple[int, int]] = []
    for xy in stops:
        cell = frame.cell_of(*xy)
        if any(abs(cell[0] - d[0]) <= 1 and abs(cell[1] - d[1]) <= 1 for d in done):
            continue
        done.append(cell)
        if here is not None:
            ly, lx = here.to_local(*xy)
            if here.inside(ly, lx) and here.connected[ly, lx]:
                continue
        # the same map from another place: what does not depend on where the robot
        # stands is computed once
        reach = (
            here.at(xy)
            if here is not None
            else Reachability(cells, frame, xy, params, fill_specks=True)
        )
        ly, lx = reach.robot_cell
        if not (reach.inside(ly, lx) and reach.turnable[ly, lx]):
            # the robot stopped a cell or two beside the cells with room to turn (a target
            # at their edge, reached within the mover's tolerance): the nearest of those it
            # connects to, where it would turn
            near = reach.nearest_target(*xy, STOP_SNAP_M)
            if near is None:
                continue
            xy = near
            reach = reach.at(xy)  # the same map: only what depends on the place again
        clusters = (
            clusters_of(reach)
            if clusters_of is not None
            else frontier_clusters(reach, ground_distance=False)
        )
        yield EarlierStop(
            (float(xy[0]), float(xy[1])),
            reach,
            clusters,
            DriveCheck.from_reachability(reach, needs, None),
        )
