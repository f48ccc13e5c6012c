"""Reading and writing world files (format ``reflex_world: 1``, YAML).

A world file, every length in metres, every angle in degrees (counter-clockwise positive,
world frame, REP-103)::

    reflex_world: 1                 # format version, required
    name: my-lab                    # required: letters, digits, '-', '_', '.'
    description: A lab with ...     # optional text
    start: {x_m: 0.0, y_m: 0.0, heading_deg: 0.0}     # required: the first sensor pose
    environment_area_m2: 48.5       # optional: area for the occupied map check
    reflector_diameter_m: 0.08      # optional default for reflectors below (0.08)
    walls:                          # open polylines, each a list of [x, y]
      - [[-1, -1], [9, -1], [9, 5], [-1, 5], [-1, -1]]
    obstacles:                      # closed polygons: a list of [x, y], or {rect: [x0, y0, x1, y1]}
      - {rect: [3, 1, 4, 2]}
    shiny:                          # optional: polylines that set the S300 reflector bit
      - [[2, -1], [3, -1]]
    reflectors:                     # [x, y] or {x_m, y_m, diameter_m}
      - [0.5, -0.9]
      - {x_m: 8.9, y_m: 4.9, diameter_m: 0.10}
    reference_poses:                # optional labelled poses
      - {label: target 1, x_m: 3.0, y_m: 0.0, heading_deg: 0}
      - {label: step 2, thesis: [-452.4, 273.2, 41.5]}   # thesis frame: cm, cm, deg clockwise

A pose's heading may be given as ``heading_rad`` (radians) instead of ``heading_deg``: the
writers use it where no number of degrees reads back as the exact heading, so a generated
world saved to a file is the same world, bit for bit.

Errors are raised as :class:`WorldFormatError`, naming the file, the line and the field.
Unknown keys are refused (a typo must not silently drop a wall).
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from reflex_gym.geometry import Pose2D, self_crossing, thesis_to_pose, wrap_angle
from reflex_gym.world.model import DEFAULT_REFLECTOR_DIAMETER_M, ReferencePose, Reflector, World
from reflex_gym.yaml_lines import LineDict, LineList, YamlError, load_yaml_with_lines

__all__ = ["FORMAT_VERSION", "WorldFormatError", "dump_world", "load_world_file", "save_world"]

FORMAT_VERSION = 1
_NAME_RE = re.compile(r"^[A-Za-z0-9_.\-]+$")
_TOP_KEYS = {
    "reflex_world",
    "name",
    "description",
    "start",
    "environment_area_m2",
    "reflector_diameter_m",
    "walls",
    "obstacles",
    "shiny",
    "reflectors",
    "reference_poses",
}
_MAX_COORD_M = 10_000.0


class WorldFormatError(ValueError):
    """A world file was refused. ``str()`` reads ``FILE:LINE: FIELD: problem``."""

    def __init__(self, path: str | Path, line: int | None, field: str, problem: str) -> None:
        self.path = str(path)
        self.line = line
        self.field = field
        self.problem = problem
        where = f"{self.path}:{line}" if line else self.path
        super().__init__(f"{where}: {field}: {problem}")


class _Ctx:
    def __init__(self, path: Path) -> None:
        self.path = path

    def fail(self, line: int | None, field: str, problem: str) -> WorldFormatError:
        return WorldFormatError(self.path, line, field, problem)


def _line_in(container: Any, key: Any, fallback: int | None) -> int | None:
    if isinstance(container, LineDict):
        return container.key_lines.get(key, container.line)
    if isinstance(container, LineList) and isinstance(key, int) and key < len(container.item_lines):
        return container.item_lines[key]
    return fallback


def _number(
    ctx: _Ctx, value: Any, field: str, line: int | None, *, positive: bool = False
) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ctx.fail(line, field, f"expected a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ctx.fail(line, field, f"must be finite, got {value!r}")
    if abs(v) > _MAX_COORD_M:
        raise ctx.fail(line, field, f"{v} is outside +-{_MAX_COORD_M:g}")
    if positive and v <= 0:
        raise ctx.fail(line, field, f"must be > 0, got {v}")
    return v


def _point(ctx: _Ctx, value: Any, field: str, line: int | None) -> tuple[float, float]:
    if not isinstance(value, list) or len(value) != 2:
        raise ctx.fail(line, field, f"expected a point [x, y] in metres, got {value!r}")
    return (
        _number(ctx, value[0], f"{field}[0]", line),
        _number(ctx, value[1], f"{field}[1]", line),
    )


def _vertices(ctx: _Ctx, value: Any, field: str, line: int | None, min_points: int) -> np.ndarray:
    if not isinstance(value, list):
        raise ctx.fail(line, field, f"expected a list of [x, y] points, got {value!r}")
    if len(value) < min_points:
        raise ctx.fail(line, field, f"needs at least {min_points} points, got {len(value)}")
    pts = [_point(ctx, p, f"{field}[{i}]", _line_in(value, i, line)) for i, p in enumerate(value)]
    arr = np.array(pts, dtype=float)
    if len(arr) >= 2 and np.any(np.all(np.diff(arr, axis=0) == 0, axis=1)):
        k = int(np.flatnonzero(np.all(np.diff(arr, axis=0) == 0, axis=1))[0])
        raise ctx.fail(
            _line_in(value, k + 1, line), f"{field}[{k + 1}]", "repeats the previous point"
        )
    return arr


def _mapping(ctx: _Ctx, value: Any, field: str, line: int | None, allowed: set[str]) -> LineDict:
    if not isinstance(value, dict):
        raise ctx.fail(line, field, f"expected a mapping, got {value!r}")
    for key in value:
        if key not in allowed:
            raise ctx.fail(
                _line_in(value, key, line),
                f"{field}.{key}",
                f"unknown key (allowed: {', '.join(sorted(allowed))})",
            )
    return value  # type: ignore[return-value]


def _pose(ctx: _Ctx, value: Any, field: str, line: int | None) -> tuple[Pose2D, str | None]:
    m = _mapping(
        ctx, value, field, line, {"x_m", "y_m", "heading_deg", "heading_rad", "thesis", "label"}
    )
    label = m.get("label")
    if label is not None and not isinstance(label, str):
        raise ctx.fail(_line_in(m, "label", line), f"{field}.label", "must be text")
    if "thesis" in m:
        if any(k in m for k in ("x_m", "y_m", "heading_deg", "heading_rad")):
            raise ctx.fail(_line_in(m, "thesis", line), field, "give either thesis or x_m/y_m")
        t = m["thesis"]
        tl = _line_in(m, "thesis", line)
        if not isinstance(t, list) or len(t) != 3:
            raise ctx.fail(tl, f"{field}.thesis", "expected [X_cm, Y_cm, heading_deg_clockwise]")
        vals = [_number(ctx, v, f"{field}.thesis[{i}]", tl) for i, v in enumerate(t)]
        return thesis_to_pose(*vals), label
    for key in ("x_m", "y_m"):
        if key not in m:
            raise ctx.fail(m.line, f"{field}.{key}", "missing")
    x = _number(ctx, m["x_m"], f"{field}.x_m", _line_in(m, "x_m", line))
    y = _number(ctx, m["y_m"], f"{field}.y_m", _line_in(m, "y_m", line))
    if "heading_rad" in m:
        if "heading_deg" in m:
            raise ctx.fail(
                _line_in(m, "heading_rad", line), field, "give heading_deg or heading_rad, not both"
            )
        h_rad = _number(
            ctx, m["heading_rad"], f"{field}.heading_rad", _line_in(m, "heading_rad", line)
        )
        return Pose2D(x, y, float(wrap_angle(h_rad))), label
    h = _number(
        ctx, m.get("heading_deg", 0.0), f"{field}.heading_deg", _line_in(m, "heading_deg", line)
    )
    return Pose2D(x, y, float(wrap_angle(math.radians(h)))), label


def _list(ctx: _Ctx, doc: LineDict, key: str) -> LineList:
    value = doc.get(key, LineList())
    if value is None:
        value = LineList()
    if not isinstance(value, list):
        raise ctx.fail(_line_in(doc, key, doc.line), key, f"expected a list, got {value!r}")
    if not isinstance(value, LineList):
        value = LineList(value)
        value.item_lines = []
    return value


def parse_world(doc: Any, path: str | Path = "<memory>") -> World:
    """Validate a parsed YAML document (from :func:`load_yaml_with_lines`) into a World."""
    ctx = _Ctx(Path(path))
    if not isinstance(doc, dict):
        raise ctx.fail(1, "document", "expected a mapping at the top level")
    if not isinstance(doc, LineDict):
        d = LineDict(doc)
        d.line, d.key_lines = 1, {}
        doc = d
    for key in doc:
        if key not in _TOP_KEYS:
            raise ctx.fail(_line_in(doc, key, 1), str(key), "unknown key")
    if "reflex_world" not in doc:
        raise ctx.fail(
            1, "reflex_world", f"missing format version (this reader knows {FORMAT_VERSION})"
        )
    ver = doc["reflex_world"]
    if ver != FORMAT_VERSION or isinstance(ver, bool):
        raise ctx.fail(
            _line_in(doc, "reflex_world", 1),
            "reflex_world",
            f"unsupported format version {ver!r} (this reader knows {FORMAT_VERSION})",
        )
    name = doc.get("name")
    if not isinstance(name, str) or not _NAME_RE.match(name):
        raise ctx.fail(
            _line_in(doc, "name", 1), "name", f"expected a name of [A-Za-z0-9_.-], got {name!r}"
        )
    description = doc.get("description", "") or ""
    if not isinstance(description, str):
        raise ctx.fail(_line_in(doc, "description", 1), "description", "must be text")
    if "start" not in doc:
        raise ctx.fail(1, "start", "missing (the robot's first sensor pose)")
    start, _ = _pose(ctx, doc["start"], "start", _line_in(doc, "start", 1))

    area = doc.get("environment_area_m2")
    if area is not None:
        area = _number(
            ctx, area, "environment_area_m2", _line_in(doc, "environment_area_m2", 1), positive=True
        )
    diameter = _number(
        ctx,
        doc.get("reflector_diameter_m", DEFAULT_REFLECTOR_DIAMETER_M),
        "reflector_diameter_m",
        _line_in(doc, "reflector_diameter_m", 1),
        positive=True,
    )

    walls = []
    wl = _list(ctx, doc, "walls")
    for i, w in enumerate(wl):
        line = _line_in(wl, i, wl.line)
        walls.append(_vertices(ctx, w, f"walls[{i}]", line, 2))
        hit = self_crossing(walls[-1], closed=False)
        if hit is not None:
            raise ctx.fail(
                line,
                f"walls[{i}]",
                f"meets itself: its edges {hit[0]} and {hit[1]} (from points {hit[0]} and "
                f"{hit[1]}) touch at ({hit[2]:g}, {hit[3]:g}) m; draw walls that cross as "
                "separate polylines",
            )
    shiny = []
    sl = _list(ctx, doc, "shiny")
    for i, w in enumerate(sl):
        shiny.append(_vertices(ctx, w, f"shiny[{i}]", _line_in(sl, i, sl.line), 2))
    obstacles = []
    ol = _list(ctx, doc, "obstacles")
    for i, o in enumerate(ol):
        line = _line_in(ol, i, ol.line)
        if isinstance(o, dict):
            m = _mapping(ctx, o, f"obstacles[{i}]", line, {"rect"})
            r = m.get("rect")
            rl = _line_in(m, "rect", line)
            if not isinstance(r, list) or len(r) != 4:
                raise ctx.fail(rl, f"obstacles[{i}].rect", "expected [x_min, y_min, x_max, y_max]")
            x0, y0, x1, y1 = (
                _number(ctx, v, f"obstacles[{i}].rect[{j}]", rl) for j, v in enumerate(r)
            )
            if x1 <= x0 or y1 <= y0:
                raise ctx.fail(rl, f"obstacles[{i}].rect", "needs x_max > x_min and y_max > y_min")
            obstacles.append(np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], dtype=float))
        else:
            obstacles.append(_vertices(ctx, o, f"obstacles[{i}]", line, 3))
            hit = self_crossing(obstacles[-1], closed=True)
            if hit is not None:
                raise ctx.fail(
                    line,
                    f"obstacles[{i}]",
                    f"is not a simple polygon: its edges {hit[0]} and {hit[1]} (from points "
                    f"{hit[0]} and {hit[1]}) meet at ({hit[2]:g}, {hit[3]:g}) m",
                )
    if not walls and not obstacles:
        raise ctx.fail(doc.line, "walls", "a world needs at least one wall or obstacle")

    reflectors = []
    rl_ = _list(ctx, doc, "reflectors")
    for i, r in enumerate(rl_):
        line = _line_in(rl_, i, rl_.line)
        if isinstance(r, dict):
            m = _mapping(ctx, r, f"reflectors[{i}]", line, {"x_m", "y_m", "diameter_m"})
            for key in ("x_m", "y_m"):
                if key not in m:
                    raise ctx.fail(line, f"reflectors[{i}].{key}", "missing")
            reflectors.append(
                Reflector(
                    _number(ctx, m["x_m"], f"reflectors[{i}].x_m", _line_in(m, "x_m", line)),
                    _number(ctx, m["y_m"], f"reflectors[{i}].y_m", _line_in(m, "y_m", line)),
                    _number(
                        ctx,
                        m.get("diameter_m", diameter),
                        f"reflectors[{i}].diameter_m",
                        _line_in(m, "diameter_m", line),
                        positive=True,
                    ),
                )
            )
        else:
            x, y = _point(ctx, r, f"reflectors[{i}]", line)
            reflectors.append(Reflector(x, y, diameter))

    refs = []
    pl = _list(ctx, doc, "reference_poses")
    for i, p in enumerate(pl):
        pose, label = _pose(ctx, p, f"reference_poses[{i}]", _line_in(pl, i, pl.line))
        refs.append(ReferencePose(label or f"pose {i + 1}", pose))

    return World(
        name=name,
        description=description.strip(),
        walls=tuple(walls),
        obstacles=tuple(obstacles),
        shiny=tuple(shiny),
        reflectors=tuple(reflectors),
        start_pose=start,
        environment_area_m2=area,
        reference_poses=tuple(refs),
        source=str(path),
    )


def load_world_file(path: str | Path) -> World:
    """Load and validate a world file; raises :class:`WorldFormatError` naming file and line."""
    path = Path(path)
    try:
        doc = load_yaml_with_lines(path)
    except YamlError as exc:
        raise WorldFormatError(path, exc.line, "yaml", exc.problem) from exc
    if doc is None:
        raise WorldFormatError(path, 1, "document", "the file is empty")
    return parse_world(doc, path)


def _r(v: float) -> float:
    """A coordinate as written: the float itself (YAML writes its shortest repr, which reads
    back as the same float)."""
    return float(v)


def exact_degrees(heading_rad: float) -> float | None:
    """Degrees that read back (``math.radians``) as exactly ``heading_rad``:
    ``math.degrees``, or the nearest float to it that does (1 in 7 headings needs one a few
    ulps away); ``None`` when none within 16 ulps does (about 1 in 11: ``math.radians``
    skips those headings)."""
    h = float(heading_rad)
    d = math.degrees(h)
    if math.radians(d) == h:
        return d
    lo = hi = d
    for _ in range(16):
        lo, hi = math.nextafter(lo, -math.inf), math.nextafter(hi, math.inf)
        for c in (lo, hi):
            if math.radians(c) == h:
                return c
    return None


def heading_entry(heading_rad: float) -> dict[str, float]:
    """How a pose's heading is written: ``{"heading_deg": ...}`` when some number of degrees
    reads back as exactly ``heading_rad`` (:func:`exact_degrees`), else
    ``{"heading_rad": ...}``."""
    d = exact_degrees(heading_rad)
    return {"heading_rad": float(heading_rad)} if d is None else {"heading_deg": d}


class _FlowList(list):
    """A list written in YAML flow style, ``[x, y]``."""


def _flow_list_representer(dumper: yaml.SafeDumper, data: _FlowList) -> yaml.Node:
    return dumper.represent_sequence("tag:yaml.org,2002:seq", data, flow_style=True)


class _Dumper(yaml.SafeDumper):
    """A SafeDumper that writes :class:`_FlowList` in flow style."""


_Dumper.add_representer(_FlowList, _flow_list_representer)


def dump_world(world: World) -> str:
    """The world as format-1 YAML text. Exact: every coordinate and heading reads back as
    the same float (:func:`load_world_file` gives the same world, so a generated world saved
    to a file explores as the suites' and the training's do)."""

    def pts(a: np.ndarray) -> _FlowList:
        return _FlowList(_FlowList([_r(x), _r(y)]) for x, y in a)

    doc: dict[str, Any] = {
        "reflex_world": FORMAT_VERSION,
        "name": world.name,
        "description": world.description,
        "start": {
            "x_m": _r(world.start_pose.x_m),
            "y_m": _r(world.start_pose.y_m),
            **heading_entry(world.start_pose.heading_rad),
        },
    }
    if world.environment_area_m2 is not None:
        doc["environment_area_m2"] = _r(world.environment_area_m2)
    doc["walls"] = [pts(w) for w in world.walls]
    if world.obstacles:
        doc["obstacles"] = [pts(o) for o in world.obstacles]
    if world.shiny:
        doc["shiny"] = [pts(s) for s in world.shiny]
    doc["reflectors"] = [
        {"x_m": _r(r.x_m), "y_m": _r(r.y_m), "diameter_m": _r(r.diameter_m)}
        for r in world.reflectors
    ]
    if world.reference_poses:
        doc["reference_poses"] = [
            {
                "label": p.label,
                "x_m": _r(p.pose.x_m),
                "y_m": _r(p.pose.y_m),
                **heading_entry(p.pose.heading_rad),
            }
            for p in world.reference_poses
        ]
    return yaml.dump(doc, Dumper=_Dumper, sort_keys=False, width=100, allow_unicode=True)


def save_world(world: World, path: str | Path) -> Path:
    """Write ``world`` to ``path`` in format 1."""
    path = Path(path)
    path.write_text(dump_world(world), encoding="utf-8")
    return path
