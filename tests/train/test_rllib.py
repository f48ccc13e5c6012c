"""``reflex train --engine rllib``: a smoke training on a local Ray instance with 2 env
runners, its run folder, and the checkpoint exploring as an agent. Needs the rllib extra;
skipped without it unless REFLEX_REQUIRE_RLLIB=1 (CI sets it: there it must run)."""

import csv
import os

import numpy as np
import pytest
import yaml

from reflex_gym.agents import ModelLoadError, make_agent
from reflex_gym.agents.learned import PolicyInterface
from reflex_gym.agents.rllib_policy import flat_observation_space, flatten_observation
from reflex_gym.apps.cli import main
from reflex_gym.envs.explore import ExploreEnv

if os.environ.get("REFLEX_REQUIRE_RLLIB") != "1":
    pytest.importorskip("ray.rllib", reason="the rllib extra is not installed")

SMOKE = [
    "rllib.train_batch_size_per_learner=64",
    "rllib.minibatch_size=32",
    "rllib.num_epochs=1",
    "rllib.rollout_fragment_length=32",
    "rllib.fcnet_hiddens=[32]",
]


@pytest.fixture(scope="module")
def rllib_run(tmp_path_factory):
    from reflex_gym.train.rllib_training import train_rllib

    out = tmp_path_factory.mktemp("rllib") / "run"
    train_rllib(out_dir=out, overrides=SMOKE, n_timesteps=128, env_runners=2, progress=False)
    return out


def test_smoke_training_writes_its_config_progress_and_checkpoint(rllib_run):
    config = yaml.safe_load((rllib_run / "config.yaml").read_text())
    assert config["engine"] == "rllib" and config["algo"] == "ppo"
    assert config["hyperparams"]["rllib"]["num_env_runners"] == 2
    assert config["timesteps"] >= 128 and config["wall_time_s"] > 0
    assert config["ray_address"] == "local" and "ray" in config["versions"]
    rows = list(csv.DictReader(open(rllib_run / "progress.csv")))
    assert len(rows) >= 2 and int(rows[-1]["env_steps"]) >= 128
    assert all(np.isfinite(float(r["episode_return_mean"])) for r in rows[1:])
    assert (rllib_run / "checkpoint" / "learner_group" / "learner" / "rl_module").is_dir()


def test_the_checkpoint_explores_as_an_agent(rllib_run):
    agent = make_agent(str(rllib_run))
    env = ExploreEnv("thesis-room", fidelity="fast")
    obs, _ = env.reset(seed=0)
    a1, _ = agent.predict(obs, None, np.array([True]), True)
    a2, _ = agent.predict(obs, None, np.array([True]), True)
    assert a1.shape == (2,) and np.all(np.abs(a1) <= 1) and np.array_equal(a1, a2)
    obs, _, _, _, info = env.step(a1)
    assert info["collisions"] == 0
    # the policy's own action: the RLModule's mean on the flattened observation
    policy = agent.model
    view = agent.interface.observe(obs)
    mean, _ = policy.predict(view, deterministic=True)
    batch, _ = policy.predict({k: v[None] for k, v in view.items()}, deterministic=True)
    assert np.allclose(batch[0], mean)


def test_the_flat_observation_is_the_interface_observation():
    interface = PolicyInterface()
    env = ExploreEnv("thesis-room", fidelity="fast")
    obs, _ = env.reset(seed=0)
    view = interface.observe(obs)
    flat = flatten_observation(view)
    space = flat_observation_space(interface.channels, interface.size)
    assert flat.shape == space.shape and space.contains(flat)
    n = interface.channels * interface.size * interface.size
    assert np.allclose(flat[:n] * 255.0, view["map"].ravel()) and np.allclose(
        flat[n:], view["pose"]
    )


def test_a_broken_rllib_run_is_named(tmp_path, rllib_run):
    run = tmp_path / "run"
    (run / "checkpoint").mkdir(parents=True)
    (run / "config.yaml").write_text((rllib_run / "config.yaml").read_text())
    with pytest.raises(ModelLoadError, match="no policy module at"):
        make_agent(str(run))
    config = yaml.safe_load((rllib_run / "config.yaml").read_text())
    config["engine"] = "sb3"
    (run / "config.yaml").write_text(yaml.safe_dump(config))
    with pytest.raises(ModelLoadError, match="engine is 'sb3', not 'rllib'"):
        make_agent(str(run))


def test_rllib_options_need_the_rllib_engine(tmp_path, capsys):
    assert main(["train", "--ray-address", "auto", "--out", str(tmp_path / "x")]) == 2
    assert "--ray-address and --env-runners need --engine rllib" in capsys.readouterr().err
    assert main(["train", "--engine", "rllib", "--algo", "a2c", "--out", str(tmp_path / "y")]) == 2
    assert "--engine rllib trains PPO" in capsys.readouterr().err
