"""The flight recorder: an MCAP log of a run, and its replay.

``reflex explore|deploy|rehearse --log FILE.mcap`` writes, with the backend's clock as the
log time (nanoseconds; simulated time in simulation):

===========================  ======================  ==============================================
topic                        schema                  what
===========================  ======================  ==============================================
``/reflex/run``              ``reflex.RunInfo``      once: fidelity, map size and resolution, robot
``/reflex/scan``             ``reflex.Scan``         every scan read, exact (ranges as float64)
``/scan``                    ``foxglove.LaserScan``  the same scan at the sensor pose (for Foxglove)
``/reflex/sensing``          ``reflex.SensingEvent`` localize / map / footprint, with the poses used
``/reflex/localization``     ``reflex.Localization`` pose, covariance and status of each fix
``/pose``                    ``foxglove.PoseInFrame`` the localized sensor pose
``/map``                     ``foxglove.Grid``       the known window of the map, after every step
``/reflex/step``             ``reflex.Step``         every row of the step table
``/reflex/base``             ``reflex.BaseCommand``  every motor command and base status read
``/s300/raw``                ``reflex.Bytes``        the raw S300 byte stream (on the robot)
===========================  ======================  ==============================================

Messages are JSON (``foxglove.*`` follow Foxglove's well-known message layouts, so Foxglove
Studio draws the scans, the pose and the map); the file is ``zstd``-compressed in chunks.
The library is ``mcap`` (the format's reference Python library, pure Python, small):
a log that Foxglove and the ``mcap`` CLI open is all a field run needs; a live view
(``foxglove-sdk``'s WebSocket server) would add a native extension and a server thread to
every run.

:func:`replay` re-runs localization and mapping from the logged scans (the localizer on the
same scans and motion priors, the map updates and footprints at the poses it finds) and
writes the same ``map.pgm`` and ``steps.csv`` as the run.
"""

from __future__ import annotations

import base64
import csv
import json
import math
import threading
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO

import numpy as np
from mcap.exceptions import McapError
from mcap.reader import NonSeekingReader
from mcap.writer import CompressionType, Writer

from reflex_gym.geometry import Pose2D
from reflex_gym.localization import LocalizerConfig, ReflectorLocalizer
from reflex_gym.mapping.map_files import save_map_server, save_png
from reflex_gym.mapping.occupancy import UNKNOWN, OccupancyGrid
from reflex_gym.motion.sensing import mark_footprint
from reflex_gym.robot import RobotParameters
from reflex_gym.scan import S300_ANGLE_MIN_RAD, S300_ANGLE_STEP_RAD, Scan

__all__ = ["FlightRecorder", "LogError", "ReplayResult", "log_info", "replay"]

_TIME_NS = 1_000_000_000


class LogError(ValueError):
    """A flight log that cannot be read or replayed; the message names the file and where."""


def _pose(p: Pose2D) -> dict[str, float]:
    return {"x_m": p.x_m, "y_m": p.y_m, "heading_rad": p.heading_rad}


def _unpose(d: dict[str, float]) -> Pose2D:
    return Pose2D(float(d["x_m"]), float(d["y_m"]), float(d["heading_rad"]))


def _b64(a: np.ndarray) -> str:
    return base64.b64encode(np.ascontiguousarray(a).tobytes()).decode("ascii")


def _stamp(time_s: float) -> dict[str, int]:
    ns = max(int(round(time_s * _TIME_NS)), 0)
    return {"sec": ns // _TIME_NS, "nsec": ns % _TIME_NS}


def _quaternion(heading_rad: float) -> dict[str, float]:
    return {"x": 0.0, "y": 0.0, "z": math.sin(heading_rad / 2), "w": math.cos(heading_rad / 2)}


def _foxglove_pose(p: Pose2D) -> dict[str, Any]:
    return {
        "position": {"x": p.x_m, "y": p.y_m, "z": 0.0},
        "orientation": _quaternion(p.heading_rad),
    }


# JSON schemas: ours, and the layouts of Foxglove's well-known messages we use
_TIME = {"type": "object", "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer"}}}
_VEC3 = {"type": "object", "properties": {k: {"type": "number"} for k in "xyz"}}
_QUAT = {"type": "object", "properties": {k: {"type": "number"} for k in "xyzw"}}
_FG_POSE = {"type": "object", "properties": {"position": _VEC3, "orientation": _QUAT}}
SCHEMAS: dict[str, dict[str, Any]] = {
    "foxglove.LaserScan": {
        "type": "object",
        "properties": {
            "timestamp": _TIME,
            "frame_id": {"type": "string"},
            "pose": _FG_POSE,
            "start_angle": {"type": "number"},
            "end_angle": {"type": "number"},
            "ranges": {"type": "array", "items": {"type": "number"}},
            "intensities": {"type": "array", "items": {"type": "number"}},
        },
    },
    "foxglove.PoseInFrame": {
        "type": "object",
        "properties": {"timestamp": _TIME, "frame_id": {"type": "string"}, "pose": _FG_POSE},
    },
    "foxglove.Grid": {
        "type": "object",
        "properties": {
            "timestamp": _TIME,
            "frame_id": {"type": "string"},
            "pose": _FG_POSE,
            "column_count": {"type": "integer"},
            "cell_size": {
                "type": "object",
                "properties": {"x": {"type": "number"}, "y": {"type": "number"}},
            },
            "row_stride": {"type": "integer"},
            "cell_stride": {"type": "integer"},
            "fields": {"type": "array", "items": {"type": "object"}},
            "data": {"type": "string", "contentEncoding": "base64"},
        },
    },
}
for _name in (
    "reflex.RunInfo",
    "reflex.Scan",
    "reflex.SensingEvent",
    "reflex.Localization",
    "reflex.Step",
    "reflex.BaseCommand",
    "reflex.Bytes",
):
    SCHEMAS[_name] = {"type": "object", "title": _name}

_TOPICS = {
    "/reflex/run": "reflex.RunInfo",
    "/reflex/scan": "reflex.Scan",
    "/scan": "foxglove.LaserScan",
    "/reflex/sensing": "reflex.SensingEvent",
    "/reflex/localization": "reflex.Localization",
    "/pose": "foxglove.PoseInFrame",
    "/map": "foxglove.Grid",
    "/reflex/step": "reflex.Step",
    "/reflex/base": "reflex.BaseCommand",
    "/s300/raw": "reflex.Bytes",
}


class _RecordedBase:
    """A base whose every command and status read goes to the log, then to the base."""

    def __init__(self, base: Any, recorder: FlightRecorder, time_fn: Callable[[], float]) -> None:
        self._base, self._rec, self._time = base, recorder, time_fn

    def _log(self, command: str, **values: Any) -> None:
        self._rec.write("/reflex/base", {"command": command, **values}, self._time())

    def home_steering(self) -> None:
        self._log("home")
        self._base.home_steering()

    def set_drive(self, command: float) -> None:
        self._log("drive", value=float(command))
        self._base.set_drive(command)

    def set_steer(self, direction: int) -> None:
        self._log("steer", value=int(direction))
        self._base.set_steer(direction)

    def stop(self) -> None:
        self._log("stop")
        self._base.stop()

    def status(self):
        st = self._base.status()
        self._log("status", status={k: getattr(st, k) for k in st.__dataclass_fields__})
        return st

    def __getattr__(self, name: str) -> Any:  # anything else the base has
        return getattr(self._base, name)


class FlightRecorder:
    """Writes a run's MCAP log (module docstring); a
    :class:`~reflex_gym.motion.sensing.SensingRecorder`. Thread-safe (the S300's reader
    thread adds raw bytes). Use as a context manager or call :meth:`close`: a run stopped by
    Ctrl-C, an exception or a lost port still ends with a complete, readable file.

    Args:
        path: the ``.mcap`` file to write (its folder is made).
        chunk_bytes: messages are compressed in chunks of about this size; a process killed
            outright loses at most the last chunk.
    """

    def __init__(self, path: str | Path, chunk_bytes: int = 256 * 1024) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file: BinaryIO = open(self.path, "wb")
        self._writer = Writer(self._file, chunk_size=chunk_bytes, compression=CompressionType.ZSTD)
        self._writer.start(profile="", library="reflex-gym")
        self._lock = threading.Lock()
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self._sequence = 0
        self._scans = 0
        self._last_time_s = 0.0
        self.counts: dict[str, int] = {}
        self.closed = False

    # -- writing ----------------------------------------------------------------------------
    def write(self, topic: str, message: dict[str, Any], time_s: float) -> None:
        """Add one JSON message on ``topic`` at ``time_s`` (the backend's clock, s)."""
        data = json.dumps(message, allow_nan=True, separators=(",", ":")).encode()
        with self._lock:
            if self.closed:
                return
            if topic not in self._channels:
                name = _TOPICS[topic]
                if name not in self._schemas:
                    schema = {"title": name, **SCHEMAS[name]}
                    self._schemas[name] = self._writer.register_schema(
                        name=name, encoding="jsonschema", data=json.dumps(schema).encode()
                    )
                self._channels[topic] = self._writer.register_channel(
                    topic=topic, message_encoding="json", schema_id=self._schemas[name]
                )
            self._last_time_s = max(self._last_time_s, float(time_s))
            ns = int(round(self._last_time_s * _TIME_NS))
            self._writer.add_message(
                self._channels[topic],
                log_time=ns,
                data=data,
                publish_time=ns,
                sequence=self._sequence,
            )
            self._sequence += 1
            self.counts[topic] = self.counts.get(topic, 0) + 1

    def run_info(
        self,
        *,
        fidelity: str,
        map_size_cells: int,
        map_resolution_m: float,
        params: RobotParameters,
        map_rule: str = "thesis",
        **extra: Any,
    ) -> None:
        """The facts replay needs (write it first): fidelity, the map's size, resolution and
        update rule, the robot; ``extra``: anything worth keeping (world, agent, command
        line)."""
        self.write(
            "/reflex/run",
            {
                "format": 1,
                "fidelity": fidelity,
                "map_size_cells": int(map_size_cells),
                "map_resolution_m": float(map_resolution_m),
                "map_rule": str(map_rule),
                "params": _params_dict(params),
                **extra,
            },
            0.0,
        )

    # SensingRecorder
    def scan(self, scan: Scan, time_s: float) -> int:
        """Log a scan read (exact, and as a Foxglove LaserScan); returns its index."""
        with self._lock:
            index = self._scans
            self._scans += 1
        msg = {
            "index": index,
            "timestamp_s": scan.timestamp_s,
            "scan_number": scan.scan_number,
            "ranges_f64": _b64(scan.ranges_m.astype("<f8")),
            "reflector": _b64(np.packbits(scan.reflector)),
        }
        for name in ("protective_field", "warning_field"):
            values = getattr(scan, name)
            if values is not None:
                msg[name] = _b64(np.packbits(values))
        self.write("/reflex/scan", msg, time_s)
        ranges = np.where(np.isfinite(scan.ranges_m), scan.ranges_m, 0.0)
        self.write(
            "/scan",
            {
                "timestamp": _stamp(time_s),
                "frame_id": "s300",
                "pose": _foxglove_pose(Pose2D(0.0, 0.0, 0.0)),
                "start_angle": S300_ANGLE_MIN_RAD,
                "end_angle": S300_ANGLE_MIN_RAD + S300_ANGLE_STEP_RAD * (len(ranges) - 1),
                "ranges": [round(float(r), 3) for r in ranges],
                "intensities": scan.reflector.astype(float).tolist(),
            },
            time_s,
        )
        return index

    def localized(self, index: int, motion: Pose2D | None, result: Any, time_s: float) -> None:
        """Log a localization: its inputs (scan index, motion prior) and its result."""
        self.write(
            "/reflex/sensing",
            {
                "kind": "localize",
                "index": index,
                "motion": None if motion is None else _pose(motion),
            },
            time_s,
        )
        pose = getattr(result, "pose", None)
        cov = getattr(result, "covariance", None)
        self.write(
            "/reflex/localization",
            {
                "index": index,
                "status": getattr(
                    getattr(result, "status", None), "value", str(getattr(result, "status", ""))
                ),
                "pose": None if pose is None else _pose(pose),
                "covariance": None if cov is None else np.asarray(cov, float).tolist(),
            },
            time_s,
        )
        if pose is not None:
            self.write(
                "/pose",
                {"timestamp": _stamp(time_s), "frame_id": "map", "pose": _foxglove_pose(pose)},
                time_s,
            )

    def mapped(self, index: int, pose: Pose2D, odometry_pose: Pose2D, time_s: float) -> None:
        """Log a map update: the scan, the sensor pose used and the odometry's."""
        self.write(
            "/reflex/sensing",
            {"kind": "map", "index": index, "pose": _pose(pose), "odometry": _pose(odometry_pose)},
            time_s,
        )

    def footprint(self, sensor_pose: Pose2D, odometry_pose: Pose2D, time_s: float) -> None:
        """Log a footprint marked free: the sensor pose used and the odometry's."""
        self.write(
            "/reflex/sensing",
            {"kind": "footprint", "pose": _pose(sensor_pose), "odometry": _pose(odometry_pose)},
            time_s,
        )

    def grown(self, pad_cells: int, time_s: float) -> None:
        """Log the map growing by ``pad_cells`` on every side (:meth:`OccupancyGrid.grow`)."""
        self.write("/reflex/sensing", {"kind": "grow", "pad_cells": int(pad_cells)}, time_s)

    def wrap_base(self, base: Any, time_fn: Callable[[], float]) -> Any:
        """``base`` with every command and status read logged on ``/reflex/base``."""
        return _RecordedBase(base, self, time_fn)

    # the run's own records
    def grid(self, grid: OccupancyGrid, time_s: float) -> None:
        """Log the known window of the map (a Foxglove Grid in the map frame)."""
        rows, cols = grid.known_window(margin_cells=1)
        cells = np.ascontiguousarray(grid.cells[rows, cols])
        x0, y0 = grid.frame.centre_of(rows.start, cols.start)
        res = grid.resolution_m
        origin = Pose2D(x0 - res / 2, y0 - res / 2, 0.0)
        self.write(
            "/map",
            {
                "timestamp": _stamp(time_s),
                "frame_id": "map",
                "pose": _foxglove_pose(origin),
                "column_count": int(cells.shape[1]),
                "cell_size": {"x": res, "y": res},
                "row_stride": int(cells.shape[1]),
                "cell_stride": 1,
                "fields": [{"name": "occupancy", "offset": 0, "type": 1}],
                "data": _b64(cells),
            },
            time_s,
        )

    def step(self, record: dict[str, Any], time_s: float) -> None:
        """Log one row of the step table."""
        self.write("/reflex/step", record, time_s)

    def raw_s300(self, data: bytes, time_s: float) -> None:
        """Log bytes as they came from the S300's port."""
        self.write("/s300/raw", {"bytes": base64.b64encode(data).decode("ascii")}, time_s)

    def close(self) -> None:
        """Finish the file (summary and footer); further messages are dropped."""
        with self._lock:
            if self.closed:
                return
            self.closed = True
            try:
                self._writer.finish()
            finally:
                self._file.close()

    def __enter__(self) -> FlightRecorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _params_dict(params: RobotParameters) -> dict[str, Any]:
    out = {}
    for name in params.__dataclass_fields__:
        v = getattr(params, name)
        out[name] = _pose(v) if isinstance(v, Pose2D) else v
    return out


def _params_from(d: dict[str, Any]) -> RobotParameters:
    kw = {}
    for name, v in d.items():
        if name in RobotParameters.__dataclass_fields__:
            kw[name] = _unpose(v) if isinstance(v, dict) else v
    return RobotParameters(**kw)


# -- reading ------------------------------------------------------------------------------------
def _messages(path: Path) -> Iterator[tuple[str, dict[str, Any], int]]:
    """(topic, decoded JSON, log time ns) of every message in file order; a file cut short
    (a killed process) yields what it holds."""
    try:
        f = open(path, "rb")
    except OSError as exc:
        raise LogError(f"{path}: cannot read: {exc.strerror or exc}") from exc
    with f:
        reader = NonSeekingReader(f)
        n = 0
        try:
            for _schema, channel, message in reader.iter_messages(log_time_order=False):
                n += 1
                try:
                    body = json.loads(message.data)
                except ValueError as exc:
                    raise LogError(
                        f"{path}: message {n} on {channel.topic} is not JSON: {exc}"
                    ) from exc
                yield channel.topic, body, message.log_time
        except (McapError, EOFError) as exc:
            if n == 0:
                raise LogError(
                    f"{path}: not an MCAP log: {str(exc) or 'the file ends at once'}"
                ) from exc
            # cut short: the messages before the cut were delivered


def log_info(path: str | Path) -> dict[str, Any]:
    """Topics and message counts of a log, and its time span (s)."""
    counts: dict[str, int] = {}
    first = last = None
    for topic, _, t in _messages(Path(path)):
        counts[topic] = counts.get(topic, 0) + 1
        first = t if first is None else min(first, t)
        last = t if last is None else max(last, t)
    return {
        "topics": {
            k: {"schema": _TOPICS.get(k, "?"), "messages": v} for k, v in sorted(counts.items())
        },
        "messages": sum(counts.values()),
        "duration_s": 0.0 if first is None else (last - first) / _TIME_NS,
    }


def _scan_from(msg: dict[str, Any]) -> Scan:
    ranges = np.frombuffer(base64.b64decode(msg["ranges_f64"]), dtype="<f8").astype(float)
    n = len(ranges)

    def bits(key: str) -> np.ndarray | None:
        if key not in msg:
            return None
        return np.unpackbits(np.frombuffer(base64.b64decode(msg[key]), np.uint8))[:n].astype(bool)

    return Scan(
        ranges_m=ranges,
        reflector=bits("reflector"),
        timestamp_s=float(msg["timestamp_s"]),
        scan_number=int(msg["scan_number"]),
        protective_field=bits("protective_field"),
        warning_field=bits("warning_field"),
    )


@dataclass
class ReplayResult:
    """What :func:`replay` rebuilt: the map, the step rows, and how the re-run compared.

    Attributes:
        grid: the map rebuilt from the logged scans.
        steps: the step table's rows as logged.
        scans, localizations, map_updates, footprints: events replayed.
        pose_mismatches: map updates or footprints where the re-run's pose differs from the
            logged one (0 when the re-run localizes as the run did).
        max_pose_error_m: the largest such difference, m.
    """

    grid: OccupancyGrid
    steps: list[dict[str, Any]] = field(default_factory=list)
    scans: int = 0
    localizations: int = 0
    map_updates: int = 0
    footprints: int = 0
    pose_mismatches: int = 0
    max_pose_error_m: float = 0.0


#: the topics replay reads (after /reflex/run)
_REPLAYED = frozenset({"/reflex/scan", "/reflex/sensing", "/reflex/step"})


def replay(path: str | Path) -> ReplayResult:
    """Re-run localization and mapping from a log's scans (module docstring)."""
    path = Path(path)
    result: ReplayResult | None = None
    localizer = ReflectorLocalizer(config=LocalizerConfig(init_scans=1))
    fidelity = "full"
    params = RobotParameters()
    scans: dict[int, Scan] = {}
    for topic, msg, _t in _messages(path):
        if topic == "/reflex/run":
            fidelity = msg["fidelity"]
            params = _params_from(msg["params"])
            n = int(msg["map_size_cells"])
            # a log without the rule was written before the evidence rule: the thesis's
            rule = msg.get("map_rule", "thesis")
            result = ReplayResult(OccupancyGrid(n, n, float(msg["map_resolution_m"]), rule=rule))
            continue
        if topic not in _REPLAYED:
            # what replay does not read (the S300's raw bytes, base commands, the live view's
            # topics): a reader thread may log the scanner's first bytes before the run's
            # first message
            continue
        if result is None:
            raise LogError(f"{path}: {topic} comes before /reflex/run (not a reflex-gym run?)")
        if topic == "/reflex/scan":
            scans[int(msg["index"])] = _scan_from(msg)
            result.scans += 1
            for old in [k for k in scans if k < int(msg["index"]) - 4]:
                del scans[old]  # each scan is localized and mapped right after it is read
        elif topic == "/reflex/sensing":
            kind = msg["kind"]
            if kind == "localize":
                motion = None if msg["motion"] is None else _unpose(msg["motion"])
                localizer.update(scans[int(msg["index"])], motion)
                result.localizations += 1
                continue
            if kind == "grow":
                result.grid.grow(int(msg["pad_cells"]))
                continue
            # the pose the run would use: localized in full fidelity (once it is), else odometry
            odometry = _unpose(msg["odometry"])
            pose = localizer.pose if fidelity == "full" and localizer.pose is not None else odometry
            logged = _unpose(msg["pose"])
            err = math.hypot(pose.x_m - logged.x_m, pose.y_m - logged.y_m)
            if err > 0 or pose.heading_rad != logged.heading_rad:
                result.pose_mismatches += 1
                result.max_pose_error_m = max(result.max_pose_error_m, err)
            if kind == "map":
                result.grid.update(scans[int(msg["index"])], pose)
                result.map_updates += 1
            elif kind == "footprint":
                mark_footprint(
                    result.grid, pose.compose(params.sensor_mount.inverse()), params, fidelity
                )
                result.footprints += 1
        elif topic == "/reflex/step":
            result.steps.append(msg)
    if result is None:
        raise LogError(f"{path}: no /reflex/run message: nothing to replay")
    return result


def write_replay(result: ReplayResult, out_dir: str | Path, fieldnames: list[str]) -> list[str]:
    """Write the rebuilt ``map.png``/``map.pgm``/``map.yaml`` and ``steps.csv``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    save_png(result.grid, out / "map.png")
    save_map_server(result.grid, out / "map")
    with open(out / "steps.csv", "w", newline="", encoding="utf-8") as f:
        writer = csv.DictWriter(f, fieldnames=fieldnames)
        writer.writeheader()
        for row in result.steps:
            writer.writerow({k: row.get(k) for k in fieldnames})
    known = int(np.count_nonzero(result.grid.cells != UNKNOWN))
    summary = {
        "scans": result.scans,
        "localizations": result.localizations,
        "map_updates": result.map_updates,
        "footprints": result.footprints,
        "steps": len(result.steps),
        "known_cells": known,
        "pose_mismatches": result.pose_mismatches,
        "max_pose_error_m": result.max_pose_error_m,
    }
    (out / "replay.json").write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    return ["map.png", "map.pgm", "map.yaml", "steps.csv", "replay.json"]
