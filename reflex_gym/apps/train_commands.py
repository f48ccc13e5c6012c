"""``reflex train`` and ``reflex evaluate``: learned explorers (:mod:`reflex_gym.train`)."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from reflex_gym.agents import make_agent
from reflex_gym.apps.common import CliError, non_negative_int, output_dir, positive_int
from reflex_gym.envs.explore import AREA_PER_STEP_M2
from reflex_gym.mapping.occupancy import MAP_RULES
from reflex_gym.motion.sensing import FIDELITIES
from reflex_gym.train.envs import SUITES, suite_worlds
from reflex_gym.train.evaluation import evaluate, markdown_table, worlds_from_paths
from reflex_gym.train.rllib_training import train_rllib
from reflex_gym.train.training import DEFAULT_ENV_ID, train

__all__ = ["add_parsers"]


def _cmd_train(args: argparse.Namespace) -> int:
    if args.engine == "rllib":
        if args.algo.lower() != "ppo" or args.resume or args.n_envs:
            raise CliError("--engine rllib trains PPO; --algo, --resume and --n-envs are SB3's")
        out = train_rllib(
            out_dir=args.out,
            env_id=args.env,
            hyperparams=args.hyperparams,
            overrides=args.set,
            n_timesteps=args.steps,
            env_runners=args.env_runners,
            seed=args.seed,
            ray_address=args.ray_address,
            command=["reflex", *args.argv],
            progress=not args.no_progress,
        )
        print(f"wrote {out}/: config.yaml, checkpoint/, progress.csv")
        return 0
    if args.ray_address or args.env_runners:
        raise CliError("--ray-address and --env-runners need --engine rllib")
    out = train(
        args.algo,
        out_dir=args.out,
        env_id=args.env,
        hyperparams=args.hyperparams,
        overrides=args.set,
        n_timesteps=args.steps,
        n_envs=args.n_envs,
        seed=args.seed,
        resume=args.resume,
        progress_bar=not args.no_progress,
        command=["reflex", *args.argv],
    )
    print(
        f"wrote {out}/: config.yaml, model.zip, best_model.zip, checkpoints/, tb/ (tensorboard --logdir {out}/tb)"
    )
    return 0


def _default_label(spec: str) -> str:
    """An agent's label in the tables: its name, or for a model path the file's stem."""
    path = Path(spec)
    return path.stem if (path.suffix or "/" in spec) else spec


def _cmd_evaluate(args: argparse.Namespace) -> int:

    agents = {}
    for spec in args.agents:
        label, _, what = spec.partition("=") if "=" in spec else ("", "", spec)
        label = label or _default_label(what)
        if not what:
            raise CliError(f"agent {spec!r}: give NAME=AGENT (an agent name or a model path)")
        if label in agents:
            raise CliError(f"agent label {label!r} is given twice: name them with NAME=PATH")
        parts = what.split(",")
        if not all(parts):
            raise CliError(f"agent {spec!r}: an empty model path between commas")
        # NAME=MODEL1,MODEL2,...: one agent trained with several seeds, a run each
        made = [make_agent(part, seed=args.seed) for part in parts]
        agents[label] = made if len(made) > 1 else made[0]
    if args.baseline is not None and args.baseline not in agents:
        raise CliError(f"--baseline {args.baseline!r}: not among the agents {', '.join(agents)}")
    worlds = worlds_from_paths(args.worlds, args.fidelity) if args.worlds else None
    n_worlds = len(worlds) if worlds is not None else len(suite_worlds(args.suite))
    n_runs = sum(len(a) if isinstance(a, list) else 1 for a in agents.values())
    t0 = time.monotonic()

    def show(done: int, total: int, agent: str, e: dict) -> None:
        bar = "#" * round(24 * done / total)
        print(
            f"\r[{bar:<24s}] {done}/{total} episodes, {time.monotonic() - t0:.0f} s; last: "
            f"{agent} on {e['world']}: {100 * e['coverage']:.1f} %, {e['end']}"[:160].ljust(160),
            end="\n" if done == total or not sys.stderr.isatty() else "",
            file=sys.stderr,
            flush=True,
        )

    print(
        f"evaluating {', '.join(agents)} on {n_worlds} worlds ({n_runs * n_worlds} episodes)",
        file=sys.stderr,
    )
    result = evaluate(
        agents,
        args.suite if worlds is None else "worlds",
        args.out,
        worlds=worlds,
        fidelity=args.fidelity,
        until=args.until,
        max_steps=args.max_steps,
        seed=args.seed,
        progress=None if args.no_progress else show,
        baseline=args.baseline,
        map_rule=args.map_rule,
    )
    print(markdown_table(result))
    print(
        f"\nwrote {args.out}/: evaluation.md, evaluation.csv, episodes.csv, coverage_vs_path.png, trajectories.png"
    )
    return 0


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """Add ``train`` and ``evaluate`` to a subcommand parser."""

    tr = sub.add_parser(
        "train",
        help="train a learned explorer with Stable-Baselines3 or Ray RLlib (the train or rllib extra)",
        description="Hyperparameters come from train/hyperparams/ALGO.yml (rllib-ppo.yml for "
        "--engine rllib), keyed by env id.",
    )
    tr.add_argument("--engine", choices=("sb3", "rllib"), default="sb3",
                    help="sb3 (default): Stable-Baselines3 on this machine; rllib: Ray RLlib's "
                    "PPO, locally or on a Ray cluster (needs the rllib extra)")  # fmt: skip
    tr.add_argument("--ray-address", default=None, metavar="ADDR",
                    help="rllib: join this Ray cluster (auto, or ray://HOST:10001) instead of "
                    "starting a local instance")  # fmt: skip
    tr.add_argument("--env-runners", type=positive_int, default=None,
                    help="rllib: env sampling processes (default: the file's num_env_runners)")  # fmt: skip
    tr.add_argument("--algo", default="ppo", help="an SB3 algorithm by name (default ppo)")
    tr.add_argument("--env", default=DEFAULT_ENV_ID, help=f"env id (default {DEFAULT_ENV_ID})")
    tr.add_argument("--hyperparams", default=None, help="a hyperparameter YAML file")
    tr.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="override a hyperparameter (YAML value, dotted keys), repeatable")  # fmt: skip
    tr.add_argument(
        "--steps", type=positive_int, default=None, help="total env steps (default: the file's)"
    )
    tr.add_argument(
        "--n-envs", type=positive_int, default=None, help="env processes (default: the file's)"
    )
    tr.add_argument("--seed", type=non_negative_int, default=0)
    tr.add_argument("--resume", default=None, help="continue from this checkpoint or model .zip")
    tr.add_argument(
        "--out", type=output_dir, default="out/train/run", help="run folder (default out/train/run)"
    )
    tr.add_argument("--no-progress", action="store_true", help="no progress bar")
    tr.set_defaults(func=_cmd_train)

    ev = sub.add_parser(
        "evaluate",
        help="score agents on a world suite: coverage, T90/T99, path, collisions; tables and plots",
    )
    ev.add_argument("agents", nargs="+", metavar="[NAME=]AGENT",
                    help="reference, frontier, random, learned, or model paths; NAME=PATH "
                    "labels one in the tables (default: the name, or the model file's stem); "
                    "NAME=PATH1,PATH2,... is one agent trained with several seeds")  # fmt: skip
    ev.add_argument("--no-progress", action="store_true", help="no progress line on stderr")
    ev.add_argument("--suite", default="heldout", choices=sorted(SUITES),
                    help="a named suite (default heldout; buildings: 20 generated floors)")  # fmt: skip
    ev.add_argument("--worlds", nargs="+", default=None, metavar="FILE|DIR",
                    help="world files or ROS map .yaml files instead of a suite; a folder means "
                    "every .yaml in it")  # fmt: skip
    ev.add_argument("--fidelity", choices=FIDELITIES, default="fast")
    ev.add_argument("--until", choices=("closed", "explored"), default="closed")
    ev.add_argument("--map-rule", choices=MAP_RULES, default="thesis",
                    help="how scans go into the map (reflex explore --help)")  # fmt: skip
    ev.add_argument("--max-steps", type=positive_int, default=None,
                    help="step limit (default: each world's budget, 60 or one step per "
                    f"{AREA_PER_STEP_M2:g} m^2)")  # fmt: skip
    ev.add_argument("--seed", type=non_negative_int, default=0)
    ev.add_argument("--baseline", default=None, metavar="NAME",
                    help="the agent the others' T95 is compared with (default frontier when "
                    "given, else the first)")  # fmt: skip
    ev.add_argument(
        "--out",
        type=output_dir,
        default="out/evaluate",
        help="output folder (default out/evaluate)",
    )
    ev.set_defaults(func=_cmd_evaluate)
