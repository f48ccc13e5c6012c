"""Nearest-frontier exploration (Yamauchi 1997; the rules of ROS ``explore_lite``).

* **Frontiers and their goals**: the one definition the env's ending also uses
  (:mod:`reflex_gym.mapping.frontiers`): free cells with an unknown 4-neighbour in
  8-connected clusters of at least ``min_frontier_size_m`` (explore_lite's
  ``min_frontier_size``), each with a goal the robot can reach and stand on within
  ``approach_m`` of it; a cluster without one is skipped.
* **Cost**: ``distance_weight * ground_distance_m - gain_weight * size_m`` (explore_lite:
  ``potential_scale`` 3.0 and ``gain_scale`` 1.0, with its Euclidean distance replaced by
  the distance over the known free space, so a frontier behind a wall is not "near"). The
  cheapest goal the robot system can drive to (straight legs, turning only where it has
  room: :class:`reflex_gym.motion.paths.DriveCheck`) is chosen; when it can drive to none,
  the cheapest it can drive to from where the robot stood at its last decisions (the robot
  system drives back the way it came: :meth:`reflex_gym.motion.mover.Mover.retrace_route`);
  when the robot stands in a pocket (its way in narrowed on the map, so no cluster has a goal
  it reaches), the cheapest goal seen from those earlier places
  (:func:`reflex_gym.motion.way_back.goals_from_earlier_stops`).
* **Blacklist**: a goal whose step did not move the robot (refused, or no progress), and a
  goal the robot got to (its frontier was not seen from there: a second visit would not see
  it either), is blacklisted for the episode, with ``blacklist_radius_m`` around it, like
  explore_lite's goals that fail or make no progress.

With no frontier left the agent names its own position (the env's termination then ends the
episode: explore_lite stops when no frontier is left).
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from typing import Any

import numpy as np

from reflex_gym.agents.base import (
    ARRIVED_M,
    MapAgent,
    MapView,
    episode_map,
    near_any,
    observed_reachability,
    remember_position,
    set_non_negative,
    update_blacklist,
)
from reflex_gym.mapping.frontiers import (
    DEFAULT_APPROACH_M,
    DEFAULT_MIN_CLUSTER_M,
    FrontierCluster,
    LazyFrontierClusters,
    cheapest_goals,
    cost_bounds,
    frontier_clusters,
)
from reflex_gym.mapping.reachability import Reachability
from reflex_gym.motion.paths import DriveCheck
from reflex_gym.motion.way_back import goals_from_earlier_stops
from reflex_gym.robot import RobotParameters, SpaceNeeds

__all__ = ["DISTANCE_WEIGHT", "GAIN_WEIGHT", "NearestFrontierAgent"]

#: the cost's weights: per metre of ground distance, per metre of cluster size (explore_lite's
#: ``potential_scale`` and ``gain_scale``)
DISTANCE_WEIGHT = 3.0
GAIN_WEIGHT = 1.0


class NearestFrontierAgent(MapAgent):
    """The classic frontier baseline (module docstring).

    Args:
        map_resolution_m: the env's cell size.
        params: the robot (its radius decides valid targets).
        min_frontier_size_m: smaller clusters are ignored.
        distance_weight, gain_weight: the cost's weights.
        approach_m: how far from its frontier a cluster's goal may lie.
        blacklist_radius_m: goals this close to a failed one are skipped.
        max_drive_checks: goals checked, cheapest first, for a way the robot can drive
            (:class:`reflex_gym.motion.paths.DriveCheck`); the first that has one is chosen.
    """

    def __init__(
        self,
        map_resolution_m: float = 0.05,
        params: RobotParameters | None = None,
        *,
        min_frontier_size_m: float = DEFAULT_MIN_CLUSTER_M,
        distance_weight: float = DISTANCE_WEIGHT,
        gain_weight: float = GAIN_WEIGHT,
        approach_m: float = DEFAULT_APPROACH_M,
        blacklist_radius_m: float = 0.5,
        max_drive_checks: int = 8,
    ) -> None:
        super().__init__(map_resolution_m, params)
        set_non_negative(
            self,
            min_frontier_size_m=min_frontier_size_m,
            distance_weight=distance_weight,
            gain_weight=gain_weight,
            approach_m=approach_m,
            blacklist_radius_m=blacklist_radius_m,
        )
        self.max_drive_checks = int(max_drive_checks)

    def new_memory(self) -> dict[str, Any]:
        return {"blacklist": [], "last_goal": None, "last_pose": None}

    #: the robot stands this close to its last goal: it got there
    ARRIVED_M = ARRIVED_M

    def frontiers(self, reach: Reachability) -> list[FrontierCluster]:
        """The frontier clusters with their goals
        (:func:`reflex_gym.mapping.frontiers.frontier_clusters`, this agent's thresholds;
        ground distances are left to :meth:`_cheapest`)."""
        return frontier_clusters(
            reach,
            min_cluster_m=self.min_frontier_size_m,
            approach_m=self.approach_m,
            ground_distance=False,
        )

    def _cheapest(
        self,
        reach: Reachability,
        clusters: Sequence[FrontierCluster] | LazyFrontierClusters,
        count: int,
        memory: dict[str, Any],
        bounds: np.ndarray | None = None,
    ) -> Iterator[tuple[float, float, FrontierCluster]]:
        """``(cost, ground distance m, cluster)`` of the ``count`` cheapest open clusters
        (:meth:`_is_open`) with a goal the robot reaches, cheapest first (ties: the earlier
        cluster): :func:`~reflex_gym.mapping.frontiers.cheapest_goals` with this agent's
        weights."""
        return cheapest_goals(
            reach,
            clusters,
            count,
            self.distance_weight,
            self.gain_weight,
            lambda c: self._is_open(c, memory),
            bounds,
        )

    def _cost_bounds(self, reach: Reachability, found: LazyFrontierClusters) -> np.ndarray:
        """For each cluster of ``found``, the least its goal can cost from where the robot
        stands (:func:`~reflex_gym.mapping.frontiers.cost_bounds`)."""
        return cost_bounds(reach, found, self.distance_weight, self.gain_weight)

    def _is_open(self, c: FrontierCluster, memory: dict[str, Any]) -> bool:
        """Has ``c`` a goal that is not within ``blacklist_radius_m`` of a blacklisted one?"""
        return c.goal_xy is not None and not near_any(
            c.goal_xy, memory["blacklist"], self.blacklist_radius_m
        )

    def decide(self, view: MapView, memory: dict[str, Any]) -> tuple[np.ndarray, dict[str, Any]]:
        here = (view.x_m, view.y_m)
        # no progress, or there already: the frontier it was for is not seen from there (a
        # goal the robot got to is not worth a second visit)
        update_blacklist(memory, here, arrived_m=self.ARRIVED_M)
        reach = observed_reachability(view, self.params, episode_map(memory))
        # goals only for the clusters that could be the cheapest (most of a big floor's are
        # far away): the same choice as with all of them
        found = LazyFrontierClusters(
            reach, min_cluster_m=self.min_frontier_size_m, approach_m=self.approach_m
        )
        bounds = self._cost_bounds(reach, found)
        # the cheapest goal the robot system can actually drive to (turns where it can); when
        # none, the cheapest it can drive to the way it came (back along its last moves)
        came_from = remember_position(memory, here)
        best, best_cost, best_distance_m = None, math.inf, math.inf
        needs = SpaceNeeds.of(self.params)
        way_back = False
        drive = DriveCheck.from_reachability(reach, needs, view.heading_rad)
        for check in (drive, drive.with_came_from(came_from)) if came_from else (drive,):
            for cost, distance_m, c in self._cheapest(
                reach, found, self.max_drive_checks, memory, bounds
            ):
                if check(c.goal_xy):
                    best, best_cost, best_distance_m = c, cost, distance_m
                    break
            if best is not None:
                way_back = check is not drive
                break
        if best is None and came_from:
            # a pocket (its way in narrowed on the map): the goals seen from where the robot
            # stood before, which it drives back to first
            earlier_stops = goals_from_earlier_stops(
                view.cells,
                view.frame,
                came_from,
                self.params,
                here=reach,
                clusters_of=self.frontiers,
            )
            for earlier in earlier_stops:
                for cost, distance_m, c in self._cheapest(
                    earlier.reach, earlier.clusters, self.max_drive_checks, memory
                ):
                    if earlier.drivable(c.goal_xy):
                        best, best_cost, best_distance_m = c, cost, distance_m
                        way_back = True
                        break
                if best is not None:
                    break
        memory["last_pose"] = here
        if best is None:
            memory["last_goal"] = None
            return view.action_for(*here), {
                "frontiers": len(found),
                "target_xy": here,
                "how": "no reachable frontier: stay",
            }
        memory["last_goal"] = best.goal_xy
        return view.action_for(*best.goal_xy), {
            "frontiers": len(found),
            "frontier_xy": best.frontier_xy,
            "target_xy": best.goal_xy,
            "cost": best_cost,
            "how": f"cost {best_cost:.2f} (distance {best_distance_m:.2f} m, size {best.size_m:.2f} m)"
            + (", the way back first" if way_back else ""),
        }
