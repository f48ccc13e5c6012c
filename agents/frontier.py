"""Nearest-frontier exploration (Yamauchi 1997; the rules of ROS ``explore_lite``).

* **Frontiers**: free cells with an unknown 4-neighbour (specks inside free space filled
  first, as for the thesis planner), grouped into 8-connected clusters; clusters smaller
  than ``min_frontier_size_m`` (cells x resolution) are ignored, like explore_lite's
  ``min_frontier_size``.
* **Goal of a cluster**: the frontier cell nearest the cluster's centroid, moved to the
  nearest cell the robot can reach and stand on (within ``approach_m``); a cluster with no
  such cell is unreachable and skipped.
* **Cost**: ``distance_weight * ground_distance_m - gain_weight * size_m`` (explore_lite:
  ``potential_scale`` 3.0 and ``gain_scale`` 1.0, with its Euclidean distance replaced by
  the distance over the known free space, so a frontier behind a wall is not "near").
* **Blacklist**: a goal whose step did not move the robot (refused, or no progress) is
  blacklisted for the episode, with ``blacklist_radius_m`` around it, like explore_lite's
  goals that fail or make no progress.

With no frontier left the agent names its own position (the env's termination then ends the
episode: explore_lite stops when no frontier is left).
"""

from __future__ import annotations

import math
from typing import Any

import cv2
import numpy as np

from reflex_gym.agents.base import MapAgent, MapView, set_non_negative
from reflex_gym.mapping.frontiers import frontier_mask
from reflex_gym.mapping.reachability import Reachability
from reflex_gym.robot import RobotParameters

__all__ = ["NearestFrontierAgent"]


class NearestFrontierAgent(MapAgent):
    """The classic frontier baseline (module docstring).

    Args:
        map_resolution_m: the env's cell size.
        params: the robot (its radius decides valid targets).
        min_frontier_size_m: smaller clusters are ignored.
        distance_weight, gain_weight: the cost's weights.
        approach_m: how far from its frontier a cluster's goal may lie.
        blacklist_radius_m: goals this close to a failed one are skipped.
    """

    def __init__(
        self,
        map_resolution_m: float = 0.05,
        params: RobotParameters | None = None,
        *,
        min_frontier_size_m: float = 0.5,
        distance_weight: float = 3.0,
        gain_weight: float = 1.0,
        approach_m: float = 1.0,
        blacklist_radius_m: float = 0.5,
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

    def new_memory(self) -> dict[str, Any]:
        return {"blacklist": [], "last_goal": None, "last_pose": None}

    def frontiers(self, reach: Reachability) -> list[dict[str, Any]]:
        """The clusters: ``size_m``, ``centroid_xy``, ``goal_xy`` (or None), ``distance_m``."""
        mask = frontier_mask(reach.cells).astype(np.uint8)
        n, labels, stats, centroids = cv2.connectedComponentsWithStats(mask, connectivity=8)
        res = reach.frame.resolution_m
        geo = reach.geodesic_m()
        out = []
        for k in range(1, n):
            size_m = float(stats[k, cv2.CC_STAT_AREA]) * res
            if size_m < self.min_frontier_size_m:
                continue
            ys, xs = np.nonzero(labels == k)
            cx, cy = centroids[k]
            j = int(np.argmin((xs - cx) ** 2 + (ys - cy) ** 2))
            fx, fy = reach.to_map(ys[j], xs[j])
            goal = reach.nearest_target(fx, fy, self.approach_m)
            dist = math.inf
            if goal is not None:
                gy, gx = reach.to_local(*goal)
                dist = float(geo[gy, gx])
            out.append(
                {
                    "size_m": size_m,
                    "centroid_xy": reach.to_map(cy, cx),
                    "frontier_xy": (fx, fy),
                    "goal_xy": goal,
                    "distance_m": dist,
                }
            )
        return out

    def decide(self, view: MapView, memory: dict[str, Any]) -> tuple[np.ndarray, dict[str, Any]]:
        here = (view.x_m, view.y_m)
        if memory["last_goal"] is not None and memory["last_pose"] is not None:
            lx, ly = memory["last_pose"]
            if math.hypot(here[0] - lx, here[1] - ly) < 0.05:
                memory["blacklist"].append(memory["last_goal"])
        reach = Reachability(
            view.cells, view.frame, view.robot_xy, self.params.radius_m, fill_specks=True
        )
        best, best_cost = None, math.inf
        clusters = self.frontiers(reach)
        for c in clusters:
            g = c["goal_xy"]
            if g is None or not math.isfinite(c["distance_m"]):
                continue
            if any(
                math.hypot(g[0] - b[0], g[1] - b[1]) <= self.blacklist_radius_m
                for b in memory["blacklist"]
            ):
                continue
            cost = self.distance_weight * c["distance_m"] - self.gain_weight * c["size_m"]
            if cost < best_cost:
                best, best_cost = c, cost
        memory["last_pose"] = here
        if best is None:
            memory["last_goal"] = None
            return view.action_for(*here), {
                "frontiers": len(clusters),
                "target_xy": here,
                "how": "no reachable frontier: stay",
            }
        memory["last_goal"] = best["goal_xy"]
        return view.action_for(*best["goal_xy"]), {
            "frontiers": len(clusters),
            "frontier_xy": best["frontier_xy"],
            "target_xy": best["goal_xy"],
            "cost": best_cost,
            "how": f"cost {best_cost:.2f} (distance {best['distance_m']:.2f} m, size {best['size_m']:.2f} m)",
        }
