"""A floor to compare against: random targets.

``mode="reachable"`` (default): a uniformly random cell the robot can reach and stand on
(known free space with room for its body), drawn again (up to ``max_draws`` times) until the
robot system can drive there, so nearly every step moves; a random walk over the known map. ``mode="uniform"``: a uniformly random action in [-1, 1]^2, which the env
mostly refuses (targets outside the known map), the floor of floors.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from reflex_gym.agents.base import MapAgent, MapView
from reflex_gym.mapping.reachability import Reachability
from reflex_gym.motion.paths import DriveCheck
from reflex_gym.robot import RobotParameters, SpaceNeeds

__all__ = ["RandomAgent"]


class RandomAgent(MapAgent):
    """Random targets (module docstring).

    Args:
        map_resolution_m: the env's cell size.
        params: the robot.
        mode: ``"reachable"`` or ``"uniform"``.
        seed: seeds the choices (``predict(deterministic=...)`` does not change them).
        max_draws: cells drawn per decision until one can be driven to.
    """

    def __init__(
        self,
        map_resolution_m: float = 0.05,
        params: RobotParameters | None = None,
        *,
        mode: str = "reachable",
        seed: int | None = None,
        max_draws: int = 10,
    ) -> None:
        super().__init__(map_resolution_m, params)
        if mode not in ("reachable", "uniform"):
            raise ValueError(f"mode must be 'reachable' or 'uniform', got {mode!r}")
        self.mode = mode
        self.rng = np.random.default_rng(seed)
        self.max_draws = int(max_draws)

    def decide(self, view: MapView, memory: dict[str, Any]) -> tuple[np.ndarray, dict[str, Any]]:
        if self.mode == "uniform":
            a = self.rng.uniform(-1.0, 1.0, 2).astype(np.float32)
            return a, {
                "target_xy": tuple(float(v) for v in a * view.half_extent_m),
                "how": "uniform",
            }
        reach = Reachability(view.cells, view.frame, view.robot_xy, self.params)
        ys, xs = np.nonzero(reach.reachable)
        if len(ys) == 0:
            here = (view.x_m, view.y_m)
            return view.action_for(*here), {"target_xy": here, "how": "nowhere to go: stay"}
        drive = DriveCheck.from_reachability(reach, SpaceNeeds.of(self.params), view.heading_rad)
        for _ in range(self.max_draws):  # one the robot system can drive to
            k = int(self.rng.integers(len(ys)))
            target = reach.to_map(ys[k], xs[k])
            if drive(target):
                break
        return view.action_for(*target), {"target_xy": target, "how": "random reachable cell"}
