"""``reflex base ...``: bring-up of the Arduino base, the first thing to run on a new robot.

``reflex base --port PORT ping|status|home|steer left|right|centre|drive PWM --seconds S|stop``.
Every action opens the port (the UNO resets and boots in about 1.5 s; the handshake waits for
it), does one thing with a timeout, stops both motors and closes the port, and prints what it
saw. ``--port`` takes anything pyserial's ``serial_for_url`` opens (``/dev/ttyACM0``, the pty
of the firmware in simavr, ``socket://``).
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable

from reflex_gym.apps.common import CliError, positive_float, positive_int
from reflex_gym.backend import BaseStatus
from reflex_gym.hardware.arduino.base import DEFAULT_BAUDRATE, ArduinoBase

__all__ = ["add_parsers", "format_status"]

#: the longest drive the bring-up tool allows, seconds (a person stands beside the robot)
MAX_DRIVE_S = 10.0


def format_status(st: BaseStatus) -> str:
    """One line: switches, homing, motor commands, the firmware's last error."""

    def flag(on: bool) -> str:
        return "ON" if on else "off"

    return (
        f"left limit {flag(st.left_limit)}, right limit {flag(st.right_limit)}, "
        f"centre mark {flag(st.centred)}, homing {'yes' if st.homing else 'no'}, "
        f"drive {st.drive:+.2f} ({round(255 * st.drive):+d} PWM), steering {st.steering:+d}, "
        f"last error {st.last_error or 'none'}"
    )


def _wait(base: ArduinoBase, done: Callable[[BaseStatus], bool], timeout_s: float) -> BaseStatus:
    """Poll ``Q`` every 50 ms until ``done(status)`` or the timeout; the last status."""
    deadline = time.monotonic() + timeout_s
    st = base.status()
    while not done(st) and time.monotonic() < deadline:
        time.sleep(0.05)
        st = base.status()
    return st


def _ping(base: ArduinoBase, args: argparse.Namespace) -> int:
    times = []
    for _ in range(5):
        t = time.perf_counter()
        base.send_raw("P")
        times.append(1e3 * (time.perf_counter() - t))
    print(
        f"reflex-base firmware {base.version} answers: ping {min(times):.1f} ms "
        f"(best of 5), {max(times):.1f} ms worst"
    )
    return 0


def _status(base: ArduinoBase, args: argparse.Namespace) -> int:
    print(format_status(base.status()))
    return 0


def _home(base: ArduinoBase, args: argparse.Namespace) -> int:
    print("homing the steering to the IR centre mark ...", flush=True)
    base.home_steering()
    st = _wait(base, lambda s: not s.homing, args.timeout)
    print(format_status(st))
    if st.homing:
        print(f"reflex: error: homing did not end within {args.timeout:g} s", file=sys.stderr)
        return 1
    if st.last_error or not st.centred:
        print(
            f"reflex: error: homing failed ({st.last_error or 'not on the mark'}): check the IR "
            "sensor and its mark",
            file=sys.stderr,
        )
        return 1
    print("homed: the steering stands on the centre mark")
    return 0


def _steer(base: ArduinoBase, args: argparse.Namespace) -> int:
    if args.where == "centre":
        return _home(base, args)
    direction, switch = (1, "left_limit") if args.where == "left" else (-1, "right_limit")
    print(f"steering {args.where} to the limit switch ...", flush=True)
    base.set_steer(direction)
    st = _wait(base, lambda s: getattr(s, switch), args.timeout)
    base.set_steer(0)
    print(format_status(st))
    if not getattr(st, switch):
        print(
            f"reflex: error: the {args.where} limit switch did not close within "
            f"{args.timeout:g} s: check the switch and the steering motor's wiring",
            file=sys.stderr,
        )
        return 1
    print(f"at the {args.where} lock")
    return 0


def _drive(base: ArduinoBase, args: argparse.Namespace) -> int:
    pwm = args.pwm
    if not -255 <= pwm <= 255:
        raise CliError(f"drive PWM must be in -255..255, got {pwm}")
    if args.seconds > MAX_DRIVE_S:
        raise CliError(f"--seconds must be at most {MAX_DRIVE_S:g} for a bring-up drive")
    print(
        f"driving at PWM {pwm:+d} for {args.seconds:g} s ({'forward' if pwm >= 0 else 'reverse'}; "
        "Ctrl-C stops) ...",
        flush=True,
    )
    base.set_drive(pwm / 255.0)
    end = time.monotonic() + args.seconds
    seen = base.status()
    while time.monotonic() < end:
        time.sleep(min(0.1, max(end - time.monotonic(), 0.0)))
        seen = base.status()  # also the keep-alive: the watchdog must not stop it
    base.stop()
    print(f"while driving: {format_status(seen)}")
    print(f"stopped: {format_status(base.status())}")
    return 0


def _stop(base: ArduinoBase, args: argparse.Namespace) -> int:
    base.stop()
    print(f"stopped: {format_status(base.status())}")
    return 0


def _cmd_base(args: argparse.Namespace) -> int:
    action = args.base_action
    print(f"opening {args.port} at {args.baud} baud (the UNO boots in about 1.5 s) ...", flush=True)
    base = ArduinoBase.open(args.port, baudrate=args.baud, boot_timeout_s=args.boot_timeout)
    try:
        return args.base_func(base, args)
    except KeyboardInterrupt:
        print("interrupted: stopping the motors", file=sys.stderr)
        return 130
    finally:
        try:
            if action != "status" and action != "ping":
                base.stop()
        finally:
            base.close()  # sends X first when the port still works


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """Add ``base`` to the ``reflex`` command line."""
    b = sub.add_parser(
        "base",
        help="Arduino base bring-up: ping, status, home, steer, short drives, stop",
        description="Talk to the reflex-base firmware, one action at a time, with timeouts; "
        "every action ends with both motors stopped.",
    )
    b.add_argument("--port", required=True, help="serial port or pyserial URL of the Arduino")
    b.add_argument("--baud", type=positive_int, default=DEFAULT_BAUDRATE,
                   help=f"baud rate (default {DEFAULT_BAUDRATE})")  # fmt: skip
    b.add_argument("--boot-timeout", type=positive_float, default=3.0,
                   help="seconds to wait for the firmware to answer after the port opens")  # fmt: skip
    b.add_argument("--timeout", type=positive_float, default=8.0,
                   help="seconds a homing or steering move may take (default 8)")  # fmt: skip
    actions = b.add_subparsers(dest="base_action", required=True, metavar="ACTION")
    actions.add_parser("ping", help="the firmware's version and the round-trip time").set_defaults(
        base_func=_ping
    )
    actions.add_parser(
        "status", help="limit switches, centre mark, motors, last error"
    ).set_defaults(base_func=_status)
    actions.add_parser("home", help="home the steering to the IR centre mark").set_defaults(
        base_func=_home
    )
    st = actions.add_parser("steer", help="steer to a lock (left, right) or home to the centre")
    st.add_argument("where", choices=("left", "right", "centre"))
    st.set_defaults(base_func=_steer)
    dr = actions.add_parser("drive", help="drive at a PWM (-255..255) for a few seconds, then stop")
    dr.add_argument("pwm", type=int, help="PWM -255..255 (negative: reverse)")
    dr.add_argument("--seconds", type=positive_float, default=1.0,
                    help=f"how long (default 1, at most {MAX_DRIVE_S:g})")  # fmt: skip
    dr.set_defaults(base_func=_drive)
    actions.add_parser("stop", help="stop both motors").set_defaults(base_func=_stop)
    b.set_defaults(func=_cmd_base)
