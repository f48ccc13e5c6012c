"""``reflex s300 ...``: bring-up tools for a real scanner (record, decode, view).

``--emulate WORLD`` feeds the port from the built-in emulator (for ``loop://``), so every tool
can be tried without hardware.
"""

from __future__ import annotations

import argparse
import json
import math
import signal
import sys
import threading
import time
from pathlib import Path

import serial

from reflex_gym.apps.common import output_file, positive_float, positive_int
from reflex_gym.geometry import Pose2D
from reflex_gym.hardware.s300.driver import S300, S300ConnectionError, check_baudrate
from reflex_gym.hardware.s300.emulator import S300Emulator
from reflex_gym.hardware.s300.stream import TelegramStream
from reflex_gym.localization import extract_reflectors
from reflex_gym.render import SCAN_LEGEND_BGR, Canvas, annotate, draw_scan, save_image
from reflex_gym.sim.s300 import SimulatedS300
from reflex_gym.world.load import load_world

__all__ = ["add_parsers"]


def _open_port(args: argparse.Namespace):

    check_baudrate(args.baud)
    try:
        port = serial.serial_for_url(args.port, baudrate=args.baud, timeout=0.05)
    except (serial.SerialException, ValueError) as exc:
        raise S300ConnectionError(f"cannot open {args.port}: {exc}") from exc
    emulator = None
    if args.emulate:
        world = load_world(args.emulate)
        emulator = S300Emulator(SimulatedS300(world, seed=0))
        emulator.start(port)
    return port, emulator


def _cmd_record(args: argparse.Namespace) -> int:
    port, emulator = _open_port(args)
    stream = TelegramStream()
    out = Path(args.out)
    t0 = time.monotonic()
    try:
        with out.open("wb") as f:
            while args.seconds is None or time.monotonic() - t0 < args.seconds:
                data = port.read(4096)
                if data:
                    f.write(data)
                    f.flush()
                    stream.feed(data)
    except KeyboardInterrupt:
        print("interrupted; the recording so far is kept", file=sys.stderr)
    finally:
        if emulator:
            emulator.stop()
        port.close()
    s = stream.stats
    print(
        f"wrote {out}: {s.bytes_received} bytes in {time.monotonic() - t0:.1f} s, {s.telegrams} telegrams, "
        f"{s.crc_failures} CRC failures, {s.skipped_bytes} skipped bytes"
    )
    return 0


#: files bigger than this (or of unknown size: devices, pipes) get a progress line on stderr
PROGRESS_ABOVE_BYTES = 16 * 1024 * 1024


def _print_telegram(tel, as_json: bool) -> None:
    words = tel.words
    refl = (words & 0x2000) != 0
    if as_json:
        cm = words & 0x1FFF
        ranges = [None if c == 0x1FFF else c / 100.0 for c in cm.tolist()]
        print(
            json.dumps(
                {
                    "scan_number": tel.scan_number,
                    "telegram_number": tel.telegram_number,
                    "protocol": tel.protocol,
                    "size_convention": tel.size_convention,
                    "status": tel.status,
                    "ranges_m": ranges,
                    "reflector": refl.tolist(),
                }
            )
        )
    else:
        print(
            f"scan {tel.scan_number} telegram {tel.telegram_number} protocol {tel.protocol} "
            f"status {tel.status} beams {tel.num_beams} reflector beams {int(refl.sum())}"
        )


def _cmd_decode(args: argparse.Namespace) -> int:
    path = Path(args.file)
    stream = TelegramStream()
    chunk = 65536
    interrupted = False
    try:
        f = path.open("rb")
    except OSError as exc:
        raise ValueError(f"{path}: cannot read: {exc.strerror or exc}") from exc
    with f:
        try:
            size = path.stat().st_size if path.is_file() else 0
        except OSError:
            size = 0
        progress = size == 0 or size > PROGRESS_ABOVE_BYTES
        next_report = time.monotonic() + 1.0
        # Ctrl-C ends the loop between chunks, so the counts stay whole
        stop = []
        previous = None
        if threading.current_thread() is threading.main_thread():
            previous = signal.signal(signal.SIGINT, lambda *_: stop.append(True))
        try:
            while not stop:
                try:
                    data = f.read(chunk)
                except OSError as exc:
                    raise ValueError(
                        f"{path}: read failed at byte {stream.stats.bytes_received}: "
                        f"{exc.strerror or exc}"
                    ) from exc
                if not data:
                    break
                for tel in stream.feed(data):
                    _print_telegram(tel, args.json)
                if progress and time.monotonic() >= next_report:
                    done = stream.stats.bytes_received
                    of = f" of {size / 1e6:.1f} MB ({100 * done / size:.0f} %)" if size else ""
                    print(
                        f"decode: {done / 1e6:.1f} MB read{of}, {stream.stats.telegrams} telegrams",
                        file=sys.stderr,
                    )
                    next_report = time.monotonic() + 1.0
        finally:
            if previous is not None:
                signal.signal(signal.SIGINT, previous)
        if stop:
            interrupted = True
            print(
                f"interrupted at byte {stream.stats.bytes_received}; counts so far:",
                file=sys.stderr,
            )
    stream.flush()
    s = stream.stats
    if args.json:
        print(
            json.dumps(
                {
                    "telegrams": s.telegrams,
                    "crc_failures": s.crc_failures,
                    "skipped_bytes": s.skipped_bytes,
                    "bytes": s.bytes_received,
                    "other_blocks": s.other_blocks,
                    "malformed": s.malformed,
                    "size_convention": stream.convention,
                    "convention_changes": s.convention_changes,
                }
            )
        )
    else:
        print(
            f"{s.telegrams} telegrams, {s.crc_failures} CRC failures, {s.skipped_bytes} skipped bytes "
            f"of {s.bytes_received}"
            + (f", {s.other_blocks} other blocks" if s.other_blocks else "")
            + (f", {s.malformed} malformed" if s.malformed else "")
            + (
                f", size convention changed {s.convention_changes} times"
                if s.convention_changes
                else ""
            )
        )
    return 130 if interrupted else 0


def _cmd_view(args: argparse.Namespace) -> int:

    port, emulator = _open_port(args)
    dev = S300(port, timeout_s=args.timeout)
    shown = 0
    try:
        with dev:
            while args.scans is None or shown < args.scans:
                scan = dev.read_scan()
                obs = extract_reflectors(scan).observations
                desc = ", ".join(
                    f"{o.range_m:.2f} m @ {math.degrees(o.bearing_rad):+.1f} deg" for o in obs
                )
                print(
                    f"scan {scan.scan_number}: {int(scan.valid().sum())}/541 returns, {len(obs)} reflectors"
                    + (f": {desc}" if desc else "")
                )
                if args.png:
                    canvas = Canvas(-10, -10, 10, 10, 40.0)
                    draw_scan(canvas, scan, Pose2D(0.0, 0.0, 0.0))
                    img = annotate(
                        canvas.image,
                        f"S300 on {args.port}: scan {scan.scan_number}",
                        SCAN_LEGEND_BGR,
                        canvas.pixels_per_m,
                        subtitle=f"{int(scan.valid().sum())}/541 returns, {len(obs)} reflectors; "
                        "the scanner at the centre, looking right (+x)",
                    )
                    save_image(img, args.png)
                shown += 1
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
    finally:
        if emulator:
            emulator.stop()
    s = dev.stats
    print(
        f"{s.telegrams} telegrams, {s.crc_failures} CRC failures, {s.skipped_bytes} skipped bytes"
    )
    return 0


def add_parsers(sub: argparse._SubParsersAction) -> None:
    """Add ``reflex s300 record|decode|view`` to the ``reflex`` command line."""
    p = sub.add_parser("s300", help="S300 bring-up: record, decode and view telegrams")
    s = p.add_subparsers(dest="s300_command", required=True, metavar="ACTION")

    def port_args(q: argparse.ArgumentParser) -> None:
        q.add_argument(
            "--port",
            required=True,
            help="serial port or pyserial URL (/dev/ttyUSB0, loop://, socket://h:p)",
        )
        q.add_argument(
            "--baud", type=positive_int, default=500_000, help="baud rate (default 500000)"
        )
        q.add_argument(
            "--emulate",
            metavar="WORLD",
            default=None,
            help="feed the port from the emulator (loop://)",
        )

    r = s.add_parser("record", help="save the raw byte stream")
    port_args(r)
    r.add_argument("--out", type=output_file, required=True, help="file to write")
    r.add_argument(
        "--seconds",
        type=positive_float,
        default=None,
        help="stop after this long (default: Ctrl-C)",
    )
    r.set_defaults(func=_cmd_record)

    d = s.add_parser("decode", help="one line per valid telegram, then a summary")
    d.add_argument("file")
    d.add_argument(
        "--json", action="store_true", help="JSON Lines: one object per telegram, then a summary"
    )
    d.set_defaults(func=_cmd_decode)

    v = s.add_parser("view", help="live scans with the reflectors found")
    port_args(v)
    v.add_argument("--scans", type=positive_int, default=None, help="stop after this many scans")
    v.add_argument(
        "--png", type=output_file, default=None, help="also redraw the latest scan into this PNG"
    )
    v.add_argument(
        "--timeout", type=positive_float, default=2.0, help="seconds to wait for a telegram"
    )
    v.set_defaults(func=_cmd_view)
