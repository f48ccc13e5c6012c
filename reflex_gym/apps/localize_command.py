"""``reflex localize``: the thesis's localization resolution experiment (Table 4.1), both
methods (:mod:`reflex_gym.apps.localization_experiment`)."""

from __future__ import annotations

import argparse

from reflex_gym.apps.common import (
    load_world_arg,
    non_negative_int,
    positive_int,
    thesis_frame,
)
from reflex_gym.apps.localization_experiment import resolution_experiment

__all__ = ["add_parsers"]


def _cmd_localize(args: argparse.Namespace) -> int:
    world = load_world_arg(args.world, args.seed)
    rep = resolution_experiment(world, repetitions=args.repetitions, seed=args.seed)
    print(
        f"Resolution of the localization system in {world.name}: {rep.repetitions} repetitions, "
        f"default S300 noise; thesis frame (X right, Y forward, cm; heading clockwise, deg)"
    )
    print("estimates of the first repetition:")
    head = f"{'target':8s} {'calculated':>22s} | {'thesis method':>22s} {'error':>18s} | {'default (wls)':>22s} {'error':>18s}"
    print(head)
    print("-" * len(head))

    def fmt(p) -> str:
        x, y, t = p
        return f"({x:6.1f}, {y:6.1f}, {t:6.1f})"

    for k, truth in enumerate(rep.targets):
        tc = thesis_frame(truth)
        row = f"{k + 1:<8d} {fmt(tc):>22s}"
        for m in ("thesis", "wls"):
            est = rep.first_run[m][k]
            if est is None:
                row += f" | {'not ok':>22s} {'':>18s}"
                continue
            te = thesis_frame(est)
            dt = (te[2] - tc[2] + 180.0) % 360.0 - 180.0
            err = f"{abs(te[0] - tc[0]):4.2f} {abs(te[1] - tc[1]):4.2f} {abs(dt):5.3f}"
            row += f" | {fmt(te):>22s} {err:>18s}"
        print(row)
    print()
    print(f"RMSE over all repetitions ({rep.repetitions} x {len(rep.targets)} fixes):")
    print(
        f"{'method':16s} {'X (cm)':>8s} {'Y (cm)':>8s} {'theta (deg)':>12s} {'max pos (cm)':>13s} {'not ok':>7s}"
    )
    for m, label in (("thesis", "thesis method"), ("wls", "default (wls)")):
        st = rep.stats[m]
        # thesis X is -y, thesis Y is x
        print(
            f"{label:16s} {100 * st.rmse_y_m:8.2f} {100 * st.rmse_x_m:8.2f} {st.rmse_heading_deg:12.3f} "
            f"{100 * st.max_position_m:13.2f} {rep.failures[m]:7d}"
        )
    print(f"{'thesis real S300':16s} {1.24:8.2f} {1.50:8.2f} {0.728:12.3f} {'(Table 4.2)':>13s}")
    return 0


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """Add ``localize`` to the ``reflex`` command line."""
    lo = sub.add_parser(
        "localize", help="the thesis's localization resolution experiment, both methods"
    )
    lo.add_argument(
        "world",
        nargs="?",
        default="thesis-localization",
        help="a world with target points as reference poses",
    )
    lo.add_argument(
        "--repetitions", type=positive_int, default=100, help="noise repetitions (default 100)"
    )
    lo.add_argument("--seed", type=non_negative_int, default=0)
    lo.set_defaults(func=_cmd_localize)
