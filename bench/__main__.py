"""Run the benchmarks and print their tables: ``python -m bench [--quick] [--only NAME]``."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from . import arduino, env, explore, floors, load, localization, mapping, raycast, s300
from .common import machine_line

SUITES = {
    "raycast": raycast,
    "load": load,
    "mapping": mapping,
    "localization": localization,
    "s300": s300,
    "env": env,
    "explore": explore,
    "floors": floors,
    "arduino": arduino,
}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m bench", description=__doc__)
    p.add_argument("--quick", action="store_true", help="fewer repetitions (for a smoke run)")
    p.add_argument("--only", choices=sorted(SUITES), action="append", help="run only these suites")
    p.add_argument("--json", type=Path, default=None, help="also write all rows to this JSON file")
    args = p.parse_args(argv)
    print(f"# reflex-gym benchmarks ({machine_line()})\n")
    results = {}
    for name in args.only or list(SUITES):
        suite = SUITES[name]
        rows = suite.run(quick=args.quick)
        results[name] = rows
        print(f"## {name}: {suite.__doc__.strip().splitlines()[0]}\n")
        print(suite.format_table(rows))
        print()
        sys.stdout.flush()
    if args.json:
        args.json.write_text(json.dumps(results, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
