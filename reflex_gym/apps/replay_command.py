"""``reflex replay FILE.mcap [--out DIR] [--info]``: the flight log of a run, read back.

``--info`` lists the log's topics and message counts; otherwise localization and mapping
re-run from the logged scans and the map and step table are written again
(:func:`reflex_gym.apps.flight_recorder.replay`).
"""

from __future__ import annotations

import argparse
import json
from dataclasses import fields
from pathlib import Path

from reflex_gym.apps.common import output_dir
from reflex_gym.apps.explore_job import StepRecord
from reflex_gym.apps.flight_recorder import log_info, replay, write_replay

__all__ = ["add_parsers"]


def _cmd_replay(args: argparse.Namespace) -> int:
    path = Path(args.file)
    if args.info:
        info = log_info(path)
        if args.json:
            print(json.dumps(info, indent=2))
            return 0
        print(f"{path}: {info['messages']} messages over {info['duration_s']:.1f} s")
        width = max((len(t) for t in info["topics"]), default=5)
        for topic, t in info["topics"].items():
            print(f"  {topic:<{width}s}  {t['messages']:8d}  {t['schema']}")
        return 0
    result = replay(path)
    files = write_replay(result, args.out, [f.name for f in fields(StepRecord)])
    print(
        f"replayed {path}: {result.scans} scans, {result.localizations} localizations, "
        f"{result.map_updates} map updates, {result.footprints} footprints, "
        f"{len(result.steps)} step rows; poses that differ from the run's: "
        f"{result.pose_mismatches} (largest {result.max_pose_error_m:.3g} m)"
    )
    print(f"wrote {args.out}/: " + ", ".join(files))
    return 0 if result.pose_mismatches == 0 else 1


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """Add ``replay`` to the ``reflex`` command line."""
    r = sub.add_parser(
        "replay",
        help="read a flight log (--log run.mcap): its topics, or the map and steps rebuilt",
    )
    r.add_argument("file", help="the .mcap log")
    r.add_argument(
        "--out", type=output_dir, default="out/replay", help="output folder (default out/replay)"
    )
    r.add_argument("--info", action="store_true", help="list topics and message counts")
    r.add_argument("--json", action="store_true", help="with --info: as JSON")
    r.set_defaults(func=_cmd_replay)
