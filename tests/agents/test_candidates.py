import dataclasses
import math

import numpy as np
import pytest

from reflex_gym.agents import make_agent
from reflex_gym.agents.candidates import (
    CANDIDATE_FEATURES,
    CandidateInterface,
    information_gain,
)
from reflex_gym.agents.learned import interface_from_dict
from reflex_gym.envs.explore import ExploreEnv
from reflex_gym.mapping.occupancy import FREE, OCCUPIED, UNKNOWN
from reflex_gym.robot import RobotParameters
from reflex_gym.train.envs import CandidateInterfaceWrapper, make_training_env

RES = 0.05


def test_information_gain_counts_the_unknown_a_view_would_reach():
    cells = np.full((200, 200), UNKNOWN, np.uint8)
    assert information_gain(cells, (100, 100), 40) == pytest.approx(1.0)
    cells[:, :] = FREE
    assert information_gain(cells, (100, 100), 40) == 0.0
    # half the view unknown (x > centre), a wall stopping the rays beyond 10 cells
    cells[:, 101:] = UNKNOWN
    half = information_gain(cells, (100, 100), 40)
    assert 0.4 < half < 0.6
    cells[:, 111] = OCCUPIED
    walled = information_gain(cells, (100, 100), 40)
    assert walled < 0.5 * half
    with pytest.raises(ValueError, match="range_cells"):
        information_gain(cells, (100, 100), 0)


def _room_obs():
    """A known 4 m x 4 m room with two openings (east near, west far) and the robot at
    (0.5, 0) facing east."""
    n = 160
    cells = np.full((n, n), UNKNOWN, np.uint8)
    c, k = n // 2, 40
    cells[c - k - 1 : c + k + 1, c - k - 1 : c + k + 1] = OCCUPIED
    cells[c - k : c + k, c - k : c + k] = FREE
    cells[c - 12 : c + 12, c + k] = FREE  # a 1.2 m opening east
    cells[c - 12 : c + 12, c - k - 1] = FREE  # and west
    return {"map": cells[None], "pose": np.array([0.5, 0.0, 0.0], np.float32)}


def test_candidates_are_the_nearest_frontier_goals_with_their_features():
    iface = CandidateInterface(k=4)
    obs = _room_obs()
    cands = iface.candidates(obs, RobotParameters())
    assert len(cands) == 2
    east, west = cands
    assert east.goal_xy[0] > 1.0 and west.goal_xy[0] < -1.0  # nearest first along the ground
    assert east.ground_m < west.ground_m and east.drivable and west.drivable
    assert abs(east.turn_rad) < math.radians(30) and abs(west.turn_rad) > math.radians(150)
    assert 0.0 < east.gain <= 1.0 and east.size_m == pytest.approx(1.2, abs=0.15)
    policy_obs = iface.observe(obs, cands)
    assert iface.observation_space().contains(policy_obs)
    feats = policy_obs["candidates"]
    assert feats.shape == (4, len(CANDIDATE_FEATURES))
    assert feats[0, -1] == 1.0 and feats[1, -1] == 0.0  # the nearest flag
    assert np.all(feats[2:] == 0.0)  # empty slots
    assert list(policy_obs["action_mask"]) == [1, 1, 0, 0]
    # a blacklisted goal is not offered
    again = iface.candidates(obs, RobotParameters(), avoid=[east.goal_xy])
    assert [c.goal_xy for c in again] == [west.goal_xy]


def test_choices_masked_or_empty_fall_back_and_bad_actions_are_refused():
    iface = CandidateInterface(k=4)
    obs = _room_obs()
    cands = iface.candidates(obs, RobotParameters())
    assert iface.target(obs, cands, 1) == (cands[1].goal_xy, "candidate 1")
    target, how = iface.target(obs, cands, 3)  # an empty slot
    assert target == cands[0].goal_xy and "not valid" in how
    assert iface.target(obs, [], 0)[1] == "no candidate: stay"
    with pytest.raises(ValueError, match=r"not in 0\.\.3"):
        iface.target(obs, cands, 7)
    with pytest.raises(ValueError, match="one index"):
        iface.target(obs, cands, np.array([0, 1]))
    mask = iface.action_mask({"action_mask": np.zeros(4, np.uint8)})
    assert mask.all()  # MaskablePPO needs one valid choice: the stay


def test_the_interface_comes_back_from_its_config():
    iface = CandidateInterface(k=6, gain_range_m=5.0)
    again = interface_from_dict(iface.to_dict())
    assert again == iface
    with pytest.raises(ValueError, match="unknown key"):
        interface_from_dict({"kind": "candidates", "snap": "frontier"})
    with pytest.raises(ValueError, match="k must be"):
        CandidateInterface(k=0)


def test_the_wrapper_steps_the_env_with_the_chosen_goal():
    env = make_training_env(
        {"world": "thesis-room", "fidelity": "fast"}, CandidateInterface(k=4), max_episode_steps=3
    )
    assert isinstance(env, CandidateInterfaceWrapper)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    mask = env.action_masks()
    assert mask.dtype == bool and mask.any()
    choice = int(np.flatnonzero(mask)[0])
    obs, reward, _, _, info = env.step(choice)
    assert info["choice"] == f"candidate {choice}" and info["collisions"] == 0
    assert np.isfinite(reward)


def test_maskable_ppo_trains_and_its_model_explores(tmp_path):
    pytest.importorskip("sb3_contrib")
    from reflex_gym.train.training import train

    run = train(
        "maskable_ppo",
        out_dir=tmp_path / "mppo",
        overrides=["n_steps=16", "batch_size=16", "n_epochs=1", "interface.global_map=false"],
        n_timesteps=16,
        n_envs=1,
        eval_every_steps=10**9,
        progress_bar=False,
    )
    agent = make_agent(str(run))
    assert type(agent.model).__name__ == "MaskablePPO"
    env = ExploreEnv("thesis-room", fidelity="fast")
    obs, _ = env.reset(seed=0)
    action, _ = agent.predict(obs, None, np.array([True]), True)
    obs, _, _, _, info = env.step(action)
    assert info["collisions"] == 0 and info["path_length_m"] > 0


def test_a_goal_reached_by_driving_back_the_way_the_robot_came_is_drivable(monkeypatch):
    # the frontier agent counts a goal it reaches by driving back along where it stood
    # before (DriveCheck.with_came_from), and so does the env's ending; the candidates did
    # not: a policy in a pocket had no valid choice and stayed until the episode stalled.
    # No route from where the robot stands (as when the map narrowed round it):
    from reflex_gym.motion.paths import DriveCheck

    monkeypatch.setattr(DriveCheck, "_drive_from_start", lambda self, xy, key: False)
    iface = CandidateInterface(k=4, global_map=False)
    obs = _room_obs()
    cands = iface.candidates(obs, RobotParameters())
    assert len(cands) == 2 and not any(c.drivable for c in cands)
    back = iface.candidates(obs, RobotParameters(), came_from=[(-1.0, 0.5)])
    assert [c.goal_xy for c in back] == [c.goal_xy for c in cands]
    assert all(c.drivable for c in back)
    # look() remembers where the robot stood at its decisions
    memory: dict = {}
    earlier = {"map": obs["map"], "pose": np.array([-1.0, 0.5, 0.0], np.float32)}
    iface.look(earlier, RobotParameters(), memory)
    cands, policy_obs = iface.look(obs, RobotParameters(), memory)
    assert all(c.drivable for c in cands) and list(policy_obs["action_mask"][:2]) == [1, 1]


def _two_openings_obs():
    """The room of :func:`_room_obs` with a 0.8 m opening east, nearer the robot, and a
    3.6 m one west."""
    obs = _room_obs()
    cells = obs["map"][0].copy()
    n = cells.shape[0]
    c, k = n // 2, 40
    cells[c - k : c + k, c + k] = OCCUPIED
    cells[c - k : c + k, c - k - 1] = OCCUPIED
    cells[c - 8 : c + 8, c + k] = FREE
    cells[c - 36 : c + 36, c - k - 1] = FREE
    return {"map": cells[None], "pose": np.array([0.2, 0.0, 0.0], np.float32)}


def test_cost_order_offers_the_baselines_choice_first_and_flags_it(monkeypatch):
    # the nearest candidate is not the frontier baseline's choice: it costs a goal 3 x its
    # ground distance less its cluster's size. order="cost" ranks them so and flags the
    # cheapest the robot can drive to (choosing the nearest was 11 % longer to 95 % than
    # the baseline on the buildings; choosing by this cost, level with it)
    obs = _two_openings_obs()
    near = CandidateInterface(k=4).candidates(obs, RobotParameters())
    assert near[0].goal_xy[0] > 1.0 and near[0].size_m < 1.0  # the small east opening
    iface = CandidateInterface(k=4, order="cost")
    cheap = iface.candidates(obs, RobotParameters())
    assert [c.goal_xy for c in cheap] == [near[1].goal_xy, near[0].goal_xy]
    agent = make_agent("frontier")
    agent.predict(obs, None, np.array([True]), True)
    assert agent.last_explanations[0]["target_xy"] == cheap[0].goal_xy  # the baseline's
    flags = iface.observe(obs, cheap)["candidates"][:, -1]
    assert list(flags) == [1.0, 0.0, 0.0, 0.0]
    # the cheapest masked out: the flag moves to the cheapest the robot can drive to
    blocked = [dataclasses.replace(cheap[0], drivable=False), cheap[1]]
    assert list(iface.observe(obs, blocked)["candidates"][:2, -1]) == [0.0, 1.0]
    # the distance order keeps its flag on the first candidate, as models saved before read
    assert list(CandidateInterface(k=4).observe(obs, near)["candidates"][:2, -1]) == [1.0, 0.0]
    assert interface_from_dict({"kind": "candidates"}).order == "distance"
    with pytest.raises(ValueError, match="order must be one of"):
        CandidateInterface(order="nearest")
