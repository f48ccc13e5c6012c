"""``reflex deploy``, ``reflex rehearse`` and ``reflex emulate s300``.

* ``reflex deploy --lidar PORT --base PORT --area M2 [--agent A]``: explore with the real
  robot, with the same step table and outputs as ``reflex explore`` (map and trajectory
  written after every step; no ground truth, so no coverage figures).
* ``reflex rehearse [--world W]``: the same, against the real firmware in simavr moving a
  simulated robot and an emulated S300 scanning from where it moved (no hardware needed).
* ``reflex emulate s300 --world W``: serve S300 telegrams at 25 Hz on a pty (prints its path).
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from reflex_gym.agents import MapAgent, make_agent
from reflex_gym.apps.common import (
    non_negative_float,
    non_negative_int,
    output_dir,
    output_file,
    positive_float,
    positive_int,
)
from reflex_gym.apps.explore_job import (
    STEP_TABLE_HEADER,
    format_step,
    run_exploration,
    terminate_like_ctrl_c,
)
from reflex_gym.apps.flight_recorder import FlightRecorder
from reflex_gym.envs.explore import ExploreEnv
from reflex_gym.hardware.backend import HardwareBackend
from reflex_gym.hardware.rehearsal import RehearsalRig, open_pty
from reflex_gym.hardware.s300.emulator import S300Emulator
from reflex_gym.sim.s300 import SimulatedS300
from reflex_gym.world.load import load_world
from reflex_gym.world.raster import environment_area_m2

__all__ = ["add_parsers"]


def warm_up(agent: MapAgent) -> float:
    """Run what the robot's loop runs once, in simulation, before any port is opened: numba
    compiles its kernels on first use (seconds on a fresh installation, then cached), and a
    compile in the middle of a drive would stall the host while the motors run. A full
    fidelity look-around and one decision and move in ``thesis-room``; returns the seconds
    it took."""
    t0 = time.perf_counter()
    env = ExploreEnv("thesis-room", fidelity="full", stop_s=0.2)
    obs, _ = env.reset(seed=0)
    action, _ = agent.predict(obs, None, np.array([True]), True)
    env.step(action)
    env.close()
    agent.reset()
    return time.perf_counter() - t0


def _deploy(
    lidar: str, base_url: str, area_m2: float, args: argparse.Namespace, stop_s: float
) -> int:
    agent = make_agent(args.agent, seed=0)
    print(f"warming up (the first run compiles): {warm_up(agent):.1f} s", flush=True)
    backend = HardwareBackend.open(lidar, base_url, protective_distance_m=args.protective_distance)
    lidar_dev = backend.lidar
    try:
        env = ExploreEnv(
            fidelity="full",
            render_mode="rgb_array",
            backend=backend,
            environment_area_m2=area_m2,
            stop_s=stop_s,
        )
        out = Path(args.out)
        print(
            f"deploying the {args.agent} agent: lidar {lidar}, base {base_url}; writing to {out}/"
        )
        print(STEP_TABLE_HEADER)
        recorder = None
        if args.log:
            recorder = FlightRecorder(args.log)
            lidar_dev.s300.on_bytes = lambda data, _now: recorder.raw_s300(
                data, backend.clock.time_s
            )
        with terminate_like_ctrl_c():  # SIGTERM (systemd, kill) stops the motors as Ctrl-C does
            summary = run_exploration(
                env,
                agent,
                out,
                seed=0,
                max_steps=args.max_steps,
                on_step=lambda r: print(format_step(r), flush=True),
                recorder=recorder,
                run_facts={
                    "command": "deploy",
                    "agent": args.agent,
                    "lidar": lidar,
                    "base": base_url,
                },
            )
        lidar_dev.s300.on_bytes = None
    finally:
        backend.close()  # whatever happened: both motors off, both ports closed
    s = summary
    print(
        f"\nstopped: {s['stopped']}\nsteps {s['steps']}, path {s.get('path_length_m', 0.0):.1f} m "
        f"(odometry and localization), time {s.get('sim_time_s', 0.0):.1f} s, protective stops "
        f"{s.get('collisions', 0)}, S300 telegrams {lidar_dev.s300.stats.telegrams}, "
        f"CRC failures {lidar_dev.s300.stats.crc_failures}"
    )
    if backend.base.protective_stop_reason:
        print(f"last {backend.base.protective_stop_reason}")
    print(f"wrote {args.out}/: " + ", ".join(s["files"]))
    if "log" in s:
        print(f"flight log {s['log']['path']}: {sum(s['log']['messages'].values())} messages")
    return 130 if s["stopped"].startswith("interrupted") else 0


def _cmd_deploy(args: argparse.Namespace) -> int:
    return _deploy(args.lidar, args.base, args.area, args, args.stop_s)


def _cmd_rehearse(args: argparse.Namespace) -> int:

    world = load_world(args.world)
    area = environment_area_m2(world)
    with RehearsalRig(world) as rig:
        print(
            f"rehearsal in {world.name}: firmware in simavr on {rig.base_port}, emulated S300 on {rig.lidar_port}"
        )
        code = _deploy(rig.lidar_port, rig.base_port, area, args, args.stop_s)
        p = rig.true_pose()
        print(
            f"the simulated robot ended at x {p.x_m:.2f} m, y {p.y_m:.2f} m; contacts in the physics: {rig.collisions}"
        )
    return code


def _cmd_emulate_s300(args: argparse.Namespace) -> int:

    world = load_world(args.world)
    port, path = open_pty()
    emu = S300Emulator(SimulatedS300(world, seed=args.seed))
    print(
        f"S300 emulator for {world.name} on {path} (25 scans/s, protocol 1.03); Ctrl-C stops",
        flush=True,
    )
    emu.start(port)
    try:
        end = None if args.seconds is None else time.monotonic() + args.seconds
        while end is None or time.monotonic() < end:
            time.sleep(0.2)
    except KeyboardInterrupt:
        pass
    finally:
        emu.stop()
        port.close()
    print(f"sent {emu.telegram_number} telegrams")
    return 0


def _run_args(q: argparse.ArgumentParser, default_out: str, stop_s: float, max_steps: int) -> None:
    q.add_argument(
        "--agent", default="reference", help="reference, frontier, learned or a model path"
    )
    q.add_argument(
        "--out", type=output_dir, default=default_out, help=f"output folder (default {default_out})"
    )
    q.add_argument("--max-steps", type=positive_int, default=max_steps)
    q.add_argument(
        "--log",
        type=output_file,
        default=None,
        help="write a flight log (MCAP: raw S300 bytes, scans, localization, map, motor "
        "commands, steps) to this file; `reflex replay` reads it",
    )
    q.add_argument(
        "--stop-s",
        type=non_negative_float,
        default=stop_s,
        help=f"the stops' length, s (default {stop_s:g})",
    )
    q.add_argument(
        "--protective-distance",
        type=positive_float,
        default=0.35,
        help="stop when a beam ahead reads closer than this while driving forward, m (default 0.35)",
    )


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """Add ``deploy``, ``rehearse`` and ``emulate`` to the ``reflex`` command line."""
    d = sub.add_parser("deploy", help="explore with the real robot (S300 + Arduino base)")
    d.add_argument(
        "--lidar", required=True, help="the S300's serial port or pyserial URL (500000 baud)"
    )
    d.add_argument("--base", required=True, help="the Arduino's serial port or URL (115200 baud)")
    d.add_argument("--area", type=positive_float, required=True,
                   help="the environment's area, m^2 (the occupied map check compares with it)")  # fmt: skip
    _run_args(d, "out/deploy", 5.0, 60)
    d.set_defaults(func=_cmd_deploy)

    r = sub.add_parser(
        "rehearse", help="reflex deploy against the firmware in simavr and an emulated S300"
    )
    r.add_argument(
        "--world", default="thesis-room", help="the simulated world (default thesis-room)"
    )
    _run_args(r, "out/rehearse", 5.0, 3)
    r.set_defaults(func=_cmd_rehearse)

    e = sub.add_parser("emulate", help="device emulators")
    es = e.add_subparsers(dest="emulate_device", required=True, metavar="DEVICE")
    s = es.add_parser("s300", help="serve S300 telegrams from a simulated world on a pty")
    s.add_argument("--world", default="thesis-corridor")
    s.add_argument("--seed", type=non_negative_int, default=0)
    s.add_argument("--seconds", type=positive_float, default=None, help="stop after this long")
    s.set_defaults(func=_cmd_emulate_s300)
