import csv
import math

import numpy as np
import pytest
import yaml

pytest.importorskip("stable_baselines3")

from reflex_gym.agents import ColourSequenceAgent, RandomAgent
from reflex_gym.agents.learned import (
    LearnedAgent,
    ModelLoadError,
    PolicyInterface,
    interface_from_dict,
    load_learned_agent,
    shipped_model_dir,
)
from reflex_gym.apps.cli import main
from reflex_gym.envs.explore import ExploreEnv
from reflex_gym.train.envs import HELD_OUT_SEED0, TRAIN_SEEDS, make_training_env, suite_worlds
from reflex_gym.train.evaluation import evaluate
from reflex_gym.train.training import HYPERPARAMS_DIR, TrainConfigError, load_hyperparams, train


def test_hyperparams_come_from_yaml_with_overrides():
    hp = load_hyperparams("ppo", overrides=["reward.path_weight=0.2", "n_steps=32"])
    assert hp["reward"]["path_weight"] == 0.2 and hp["n_steps"] == 32
    assert hp["interface"]["snap"] == "frontier"
    with pytest.raises(TrainConfigError, match="no hyperparameter file"):
        load_hyperparams("ddpg")
    with pytest.raises(TrainConfigError, match="KEY=VALUE"):
        load_hyperparams("ppo", overrides=["oops"])


def test_training_and_held_out_worlds_never_meet():
    assert TRAIN_SEEDS[1] <= HELD_OUT_SEED0
    names = [w.name for w in suite_worlds("heldout")]
    assert len(names) == 30 and len(set(names)) == 30
    assert all(int(n.rsplit("-", 1)[1]) >= HELD_OUT_SEED0 for n in names)
    # the test worlds are not the validation worlds the best model is picked on
    assert not set(names) & {w.name for w in suite_worlds("heldout-small")}


def test_policy_interface_observation_and_snapped_actions():
    interface = PolicyInterface()
    env = make_training_env({"world": "thesis-room", "fidelity": "fast"}, interface, {}, 5)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    assert obs["map"].shape == (2, 64, 64)
    # the egocentric channel: the robot stands in free space at the centre
    assert obs["map"][0, 30:34, 30:34].mean() > 200
    _, reward, _, _, info = env.step(np.zeros(2, np.float32))
    # action 0 names the robot's own position: snapped to the nearest frontier goal, a move
    assert info["snap"] == "snapped to a frontier goal" and info["reached"]
    assert reward > 0  # coverage gained outweighs the metres
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.nan, 0.0], np.float32))


def test_the_training_wrappers_targets_are_those_computed_from_the_observation():
    # the training wrappers hand the policy interfaces the env's own analysis of the map
    # (ExploreEnv.frontier_analysis) instead of computing it again from the observation:
    # at every step of a building episode, the same snapped target and the same candidates
    # as computed from the observation alone; an analysis from another cell is not used
    import dataclasses

    from reflex_gym.agents.base import MapView, reachability_and_clusters
    from reflex_gym.agents.candidates import CandidateInterface
    from reflex_gym.robot import RobotParameters
    from reflex_gym.train.envs import env_analysis

    params = RobotParameters()
    kwargs = {"world": "generate:building", "fidelity": "kinematic"}
    policy = PolicyInterface()
    env = make_training_env(kwargs, policy, {}, 12)
    env.reset(seed=4)
    rng = np.random.default_rng(4)
    raw = env.unwrapped._obs()
    for _ in range(8):
        analysis = env_analysis(env)
        assert analysis is not None
        view = MapView(raw["map"][0], *(float(v) for v in raw["pose"]), 0.05)
        assert analysis.usable_for(view.frame, view.robot_xy, params)
        for _ in range(4):  # several policy points on the same map
            a = rng.uniform(-1, 1, 2)
            assert policy.target(raw, a, params, [], analysis) == policy.target(raw, a, params, [])
        a = rng.normal(0, 0.6, 2).astype(np.float32)
        _, _, term, trunc, _ = env.step(a)
        raw = env.unwrapped._obs()
        if term or trunc:
            break
    choose = CandidateInterface()
    env = make_training_env(kwargs, choose, {}, 12)
    env.reset(seed=5)
    for _ in range(6):
        raw = env.unwrapped._obs()
        analysis = env_analysis(env)
        assert choose.candidates(raw, params, None, analysis) == choose.candidates(raw, params)
        ok = np.flatnonzero(env.action_masks())
        _, _, term, trunc, _ = env.step(int(ok[0]) if len(ok) else 0)
        if term or trunc:
            break
    # the robot in another cell, or another robot: not used
    x, y = analysis.robot_xy
    frame = analysis.reach.frame
    assert not analysis.usable_for(frame, (x + 0.05, y), params)
    assert not analysis.usable_for(frame, (x, y), dataclasses.replace(params, width_m=0.3))
    view = MapView(raw["map"][0], x + 0.05, y, 0.0, 0.05)
    reach, clusters = reachability_and_clusters(view, params, analysis)
    assert clusters is None and reach.robot_xy == (x + 0.05, y)


def test_train_smoke_saves_reloads_and_evaluates(tmp_path):
    run = tmp_path / "run"
    code = main(
        [
            "train", "--steps", "256", "--n-envs", "1", "--out", str(run), "--no-progress",
            "--set", "n_steps=64", "--set", "batch_size=32", "--set", "n_epochs=1",
            "--set", "eval.every_steps=64", "--set", "eval.episodes=1", "--set", "eval.suite=smoke",
            "--set", "max_episode_steps=3",
        ]
    )  # fmt: skip
    assert code == 0
    for name in ("config.yaml", "model.zip", "best_model.zip", "evaluations.npz"):
        assert (run / name).is_file(), name
    assert list((run / "checkpoints").glob("ppo_*_steps.zip"))
    assert list((run / "tb").iterdir())
    config = yaml.safe_load((run / "config.yaml").read_text())
    assert config["algo"] == "ppo" and config["timesteps"] >= 256 and "train" in config["command"]
    assert config["hyperparams"]["n_steps"] == 64 and config["interface"]["size"] == 64
    agent = load_learned_agent(run)
    # a checkpoint finds the run's config one folder up
    load_learned_agent(sorted((run / "checkpoints").glob("*.zip"))[0])
    # resume continues from the checkpoint
    ckpt = sorted((run / "checkpoints").glob("*.zip"))[0]
    assert main(["train", "--steps", "64", "--n-envs", "1", "--out", str(tmp_path / "r2"),
                 "--no-progress", "--resume", str(ckpt), "--set", "n_steps=64",
                 "--set", "eval.suite=smoke", "--set", "eval.episodes=1",
                 "--set", "max_episode_steps=3"]) == 0  # fmt: skip
    assert yaml.safe_load((tmp_path / "r2" / "config.yaml").read_text())["resumed_from"] == str(
        ckpt
    )
    result = evaluate({"learned": agent}, "smoke", tmp_path / "eval", max_steps=2)
    assert len(result["episodes"]["learned"]) == 2
    assert (tmp_path / "eval" / "evaluation.md").exists()


def test_evaluate_metrics_tables_and_plots(tmp_path):
    agents = {"reference": ColourSequenceAgent(), "random": RandomAgent(seed=0)}
    result = evaluate(agents, "smoke", tmp_path, max_steps=4)
    for name in (
        "evaluation.md",
        "evaluation.csv",
        "episodes.csv",
        "coverage_vs_path.png",
        "trajectories.png",
    ):
        assert (tmp_path / name).stat().st_size > 100, name
    for eps in result["episodes"].values():
        for e in eps:
            t90, t95, t99 = e["T90_m"], e["T95_m"], e["T99_m"]
            assert t90 <= t95 <= t99  # inf when never reached
            assert 0.0 <= e["coverage"] <= 1.0 and e["collisions"] == 0
            if math.isfinite(t95):
                assert e["curve"][e["T95_steps"], 3] >= 0.95
    rows = list(csv.DictReader(open(tmp_path / "episodes.csv")))
    assert len(rows) == 4
    assert "| reference |" in (tmp_path / "evaluation.md").read_text()


def test_unreadable_models_name_the_file(tmp_path):
    bad = tmp_path / "m.zip"
    bad.write_bytes(b"junk")
    with pytest.raises(ModelLoadError, match="not a zip"):
        load_learned_agent(bad)
    import zipfile

    with zipfile.ZipFile(tmp_path / "ok.zip", "w") as z:
        z.writestr("data", "{}")
    with pytest.raises(ModelLoadError, match=r"config\.yaml"):
        load_learned_agent(tmp_path / "ok.zip")
    (tmp_path / "config.yaml").write_text("algo: ppo\ninterface: {size: 10}\n")
    with pytest.raises(ModelLoadError, match="size must be >= 36"):
        load_learned_agent(tmp_path / "ok.zip")


@pytest.mark.skipif(
    not (shipped_model_dir() / "config.yaml").exists(), reason="no shipped policy yet"
)
def test_the_shipped_policy_loads_and_explores_one_episode(tmp_path):
    code = main(["explore", "--agent", "learned", "--world", "thesis-room", "--fidelity", "fast",
                 "--out", str(tmp_path), "--max-steps", "6"])  # fmt: skip
    assert code == 0
    summary = yaml.safe_load((tmp_path / "summary.json").read_text())
    assert summary["coverage"] > 0.9 and summary["collisions"] == 0


def test_a_loaded_policy_runs_on_one_torch_thread():
    import torch

    before = torch.get_num_threads()
    try:
        torch.set_num_threads(2)
        load_learned_agent("learned")
        assert torch.get_num_threads() == 1  # torch's default was one per core
        torch.set_num_threads(2)
        load_learned_agent("learned", torch_threads=None)
        assert torch.get_num_threads() == 2  # left as it was
        with pytest.raises(ValueError, match="torch_threads must be >= 1"):
            load_learned_agent("learned", torch_threads=0)
    finally:
        torch.set_num_threads(before)


def test_snapping_skips_goals_that_did_not_move_the_robot():
    from reflex_gym.agents.learned import update_blacklist

    interface = PolicyInterface()
    env = make_training_env({"world": "thesis-corridor", "fidelity": "fast"}, interface, {}, 5)
    env.reset(seed=0)
    raw = env._raw
    params = env.params
    first, _, how = interface.target(raw, np.zeros(2), params)
    assert how == "snapped to a frontier goal"
    second, _, _ = interface.target(raw, np.zeros(2), params, avoid=[first])
    assert np.hypot(second[0] - first[0], second[1] - first[1]) > 0.5
    memory = {"last_goal": first, "last_pose": (0.0, 0.0)}
    assert update_blacklist(memory, (0.01, 0.0)) == [first]  # did not move: blacklisted
    memory = {"last_goal": first, "last_pose": (0.0, 0.0)}
    assert update_blacklist(memory, (1.0, 0.0)) == []


def test_the_learned_agent_does_not_snap_again_to_a_goal_it_got_to():
    # the robot drove to the frontier goal it was sent to and its scan there showed nothing
    # new (the same map): the goal is where it stands, the frontier is not seen from there,
    # and the policy naming the same point again (action 0) must not send it there again
    # (it did, step after step, with a drive-in goal in a doorway)
    from reflex_gym.agents.base import MapView

    class StayPolicy:  # names the robot's own position
        def predict(self, obs, deterministic=True):
            return np.zeros(2, np.float32), None

    interface = PolicyInterface()
    env = make_training_env({"world": "thesis-obstacles", "fidelity": "fast"}, interface, {}, 5)
    env.reset(seed=0)  # five frontier clusters with goals
    raw = env._raw
    goal, _, how = interface.target(raw, np.zeros(2), env.params)
    assert how == "snapped to a frontier goal"
    agent = LearnedAgent(StayPolicy(), interface, env.params)
    x0, y0, th = (float(v) for v in raw["pose"])
    there = MapView(raw["map"][0], goal[0], goal[1], th, interface.map_resolution_m)
    memory = {"last_goal": goal, "last_pose": (x0, y0)}
    _, explanation = agent.decide(there, memory)
    assert explanation["how"] == "snapped to a frontier goal"
    assert math.dist(explanation["target_xy"], goal) > 0.25  # another cluster's
    assert memory["blacklist"] == [goal]


def test_snapping_looks_further_when_the_robot_can_drive_to_none_of_the_nearest(monkeypatch):
    # the nearest goals all undrivable: the next nearest one it can drive to, not the nearest
    # anyway (a move that cannot succeed; on gen-building-900002 it drove 47 m and stopped in
    # a corner from which nothing was reachable, and the episode stalled at 62 %)
    import reflex_gym.agents.learned as learned
    from reflex_gym.motion.paths import DriveCheck

    interface = PolicyInterface()
    env = make_training_env({"world": "thesis-obstacles", "fidelity": "fast"}, interface, {}, 5)
    env.reset(seed=0)  # five frontier clusters with goals
    raw = env._raw
    monkeypatch.setattr(DriveCheck, "__call__", lambda self, xy: False)
    nearest, _, _ = interface.target(raw, np.zeros(2), env.params)  # none drivable: nearest
    monkeypatch.setattr(learned, "MAX_DRIVE_CHECKS", 1)
    monkeypatch.setattr(DriveCheck, "__call__", lambda self, xy: math.dist(xy, nearest) > 0.01)
    target, _, how = interface.target(raw, np.zeros(2), env.params)
    assert how == "snapped to a frontier goal" and math.dist(target, nearest) > 0.25
    monkeypatch.setattr(learned, "MAX_FURTHER_DRIVE_CHECKS", 0)  # as before
    target, _, _ = interface.target(raw, np.zeros(2), env.params)
    assert target == nearest


HYPERPARAMETER_FILES = sorted(p.stem for p in HYPERPARAMS_DIR.glob("*.yml"))


def test_both_algorithms_and_the_rllib_engine_have_a_hyperparameter_file():
    assert HYPERPARAMETER_FILES == ["a2c", "maskable_ppo", "ppo", "rllib-ppo"]


@pytest.mark.parametrize("algo", HYPERPARAMETER_FILES)
def test_every_hyperparameter_file_loads_for_every_env_it_names(algo):
    doc = yaml.safe_load((HYPERPARAMS_DIR / f"{algo}.yml").read_text())
    for env_id in doc:
        hp = load_hyperparams(algo, env_id, required=("n_timesteps", "env_kwargs", "interface"))
        interface_from_dict(hp["interface"])  # the interface it names is valid
        assert hp["n_timesteps"] > 0 and hp["env_kwargs"]["fidelity"] == "kinematic"
        # the training worlds include the generated buildings, and their env accepts them
        world = hp["env_kwargs"]["world"]
        assert world.startswith("generate:") and "building" in world.split(":", 1)[1].split(",")
        if algo == "ppo":  # (the same string in every file) the env draws them
            env = ExploreEnv(world, fidelity="kinematic")
            drawn = set()
            for seed in range(8):
                env.reset(seed=seed)
                drawn.add(env.world.name.split("-")[1])
            assert "building" in drawn and len(drawn) >= 3, drawn


def test_a2c_trains_from_its_file_and_the_model_loads_as_an_agent(tmp_path):
    hp = load_hyperparams("a2c")
    run = train(
        "a2c",
        out_dir=tmp_path / "a2c",
        n_timesteps=hp["n_steps"],  # one rollout of one env
        n_envs=1,
        eval_every_steps=10**9,
        progress_bar=False,
    )
    config = yaml.safe_load((run / "config.yaml").read_text())
    assert config["algo"] == "a2c" and config["timesteps"] == hp["n_steps"]
    for key in ("learning_rate", "gamma", "gae_lambda", "ent_coef", "policy_kwargs"):
        assert config["hyperparams"][key] == hp[key]
    agent = load_learned_agent(run)
    assert type(agent.model).__name__ == "A2C"
    assert agent.model.gamma == hp["gamma"] and agent.model.n_steps == hp["n_steps"]


def test_training_logs_exploration_measures_per_episode_to_tensorboard(tmp_path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    run = train(
        "ppo",
        out_dir=tmp_path / "ppo",
        overrides=["n_steps=64", "batch_size=32", "n_epochs=1"],
        n_timesteps=64,
        n_envs=1,
        eval_every_steps=10**9,
        progress_bar=False,
    )
    (events,) = (run / "tb").glob("*")
    acc = EventAccumulator(str(events))
    acc.Reload()
    tags = set(acc.Tags()["scalars"])
    for key in ("final_coverage", "path_m", "reached", "steps", "episodes"):
        assert f"explore/{key}" in tags, key
    (cov,) = acc.Scalars("explore/final_coverage")
    assert 0.0 < cov.value <= 1.0
