"""An episode depends on the world, the seed and the version, not on the process: the same
steps with another ``PYTHONHASHSEED`` (string hashes, the order of sets of strings and the
heap's layout differ). A guard: OpenCV's IPP distance transform once made a fast-fidelity
episode differ at its 48th move (``tests/mapping/test_distance.py`` tests that cause
directly); these 10 kinematic moves would catch an order that depends on the process (a set
of strings iterated, an ``id()`` sorted), at 15 s."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

_EPISODE = """
import json, sys
import numpy as np
from reflex_gym.agents import ColourSequenceAgent
from reflex_gym.envs.explore import ExploreEnv
from reflex_gym.train.envs import suite_worlds

env = ExploreEnv(suite_worlds("buildings")[0], fidelity="kinematic", stop_on=("no_frontier", "stall"))
agent = ColourSequenceAgent()
obs, info = env.reset(seed=0)
out = []
for k in range(10):
    a, _ = agent.predict(obs, None, np.array([k == 0]), True)
    obs, r, term, trunc, info = env.step(a)
    p = env.system.robot_pose_map()
    out.append([[float(v) for v in a], [p.x_m, p.y_m, p.heading_rad], info["step_reason"],
                float(info["coverage"]), int(obs["map"].astype(np.int64).sum())])
    if term or trunc:
        break
json.dump(out, sys.stdout)
"""


def _episode(hash_seed: str) -> list:
    env = dict(os.environ, PYTHONHASHSEED=hash_seed)
    root = Path(__file__).resolve().parents[2]
    done = subprocess.run(
        [sys.executable, "-c", _EPISODE],
        env=env,
        cwd=root,
        capture_output=True,
        text=True,
        timeout=600,
        check=True,
    )
    return json.loads(done.stdout)


def test_the_same_episode_with_another_hash_seed() -> None:
    a = _episode("0")
    b = _episode("2")
    assert len(a) == 10  # ten moves of gen-building-900000, none the last
    assert a == b  # every action, pose (bit for bit), reason, coverage and map
