"""The Arduino base: command round trips through the host driver to the real firmware in simavr."""

from __future__ import annotations

import time

import numpy as np


def run(quick: bool = False) -> dict:
    """Round-trip times of ``status()`` (Q, an 80-byte reply) and ``set_drive`` (D)."""
    from reflex_gym.hardware.arduino.base import ArduinoBase
    from reflex_gym.hardware.arduino.simavr import SimulatedArduino, firmware_built

    if not firmware_built():
        return {"skipped": "firmware not built: make -C hardware/firmware firmware harness"}
    n = 50 if quick else 300
    out = {}
    with SimulatedArduino() as sim, ArduinoBase.open(sim.pty) as base:
        for name, call in (
            ("status()", base.status),
            ("set_drive(0.2)", lambda: base.set_drive(0.2)),
        ):
            ts = []
            for _ in range(n):
                t = time.perf_counter()
                call()
                ts.append(time.perf_counter() - t)
            out[name] = {
                "n": n,
                "p50_ms": 1e3 * float(np.median(ts)),
                "p95_ms": 1e3 * float(np.percentile(ts, 95)),
            }
        base.stop()
    return out


def format_table(result: dict) -> str:
    """A Markdown table of :func:`run`'s result."""
    if "skipped" in result:
        return f"skipped: {result['skipped']}"
    lines = ["| command | calls | p50 ms | p95 ms |", "|---|---:|---:|---:|"]
    for name, r in result.items():
        lines.append(f"| {name} | {r['n']} | {r['p50_ms']:.2f} | {r['p95_ms']:.2f} |")
    lines.append("")
    lines.append("(115200 baud: the 80-byte STATUS line alone takes 7 ms on the wire.)")
    return "\n".join(lines)
