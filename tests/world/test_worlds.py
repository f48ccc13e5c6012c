import math
import textwrap

import numpy as np
import pytest

from reflex_gym.world.format import WorldFormatError, dump_world, load_world_file, save_world
from reflex_gym.world.load import BUILTIN_WORLDS, UnknownWorldError, load_world
from reflex_gym.world.placement import evaluate_placement
from reflex_gym.world.raster import DEFAULT_ROBOT_RADIUS_M, rasterize_world

EXPECTED_REFLECTORS = {"thesis-corridor": 11, "thesis-room": 9, "thesis-obstacles": 8}


@pytest.mark.parametrize("name", BUILTIN_WORLDS)
def test_builtin_worlds_load_and_are_consistent_with_the_thesis(name):
    world = load_world(name)
    assert world.name == name and world.source == f"builtin:{name}"
    if name in EXPECTED_REFLECTORS:
        assert len(world.reflectors) == EXPECTED_REFLECTORS[name]
    assert all(r.diameter_m == 0.08 for r in world.reflectors)
    raster = rasterize_world(world)
    # the start and every recorded robot position lie in free space, with room for the robot
    assert raster.is_free_point(world.start_pose.x_m, world.start_pose.y_m, DEFAULT_ROBOT_RADIUS_M)
    for rp in world.reference_poses:
        assert raster.is_free_point(rp.pose.x_m, rp.pose.y_m, DEFAULT_ROBOT_RADIUS_M), rp.label
    # the enclosure is closed: the free space does not reach the raster's border
    fc = raster.free_connected
    assert not (fc[0].any() or fc[-1].any() or fc[:, 0].any() or fc[:, -1].any())
    # at least three reflectors visible from everywhere the robot can go
    report = evaluate_placement(world, raster=raster)
    assert report.ok and report.min_visible >= 3
    assert report.worst_gdop < 3.0


def test_localization_targets_are_table_4_1():
    world = load_world("thesis-localization")
    got = [
        (p.pose.x_m, p.pose.y_m, round(math.degrees(p.pose.heading_rad), 6))
        for p in world.reference_poses
    ]
    assert got == [
        (3.0, 0.0, 0.0),
        (3.0, 3.0, 0.0),
        (5.0, 3.0, -90.0),
        (5.0, 0.0, 90.0),
        (7.5, 0.0, -45.0),
        (7.5, 3.0, -135.0),
    ]
    assert not world.obstacles


def test_room_has_a_door_through_the_paper_wall():
    world = load_world("thesis-room")
    raster = rasterize_world(world)
    step3 = next(p for p in world.reference_poses if p.label == "step 3").pose
    step4 = next(p for p in world.reference_poses if p.label == "step 4").pose
    # both areas belong to one free region, joined through the door
    assert raster.is_free_point(step3.x_m, step3.y_m) and raster.is_free_point(step4.x_m, step4.y_m)
    assert raster.robot_reachable[raster.cell_of(step4.x_m, step4.y_m)]


def test_unknown_world_name():
    with pytest.raises(UnknownWorldError, match="thesis-corridor"):
        load_world("no-such-world")


def write(tmp_path, text):
    p = tmp_path / "w.yaml"
    p.write_text(textwrap.dedent(text))
    return p


GOOD = """\
    reflex_world: 1
    name: t
    start: {x_m: 0, y_m: 0}
    walls:
      - [[-1, -1], [1, -1], [1, 1], [-1, 1], [-1, -1]]
    obstacles:
      - {rect: [0.2, 0.2, 0.4, 0.4]}
    reflectors:
      - [0.9, 0.9]
      - {x_m: -0.9, y_m: 0.9, diameter_m: 0.1}
"""


def test_world_file_round_trip(tmp_path):
    w = load_world_file(write(tmp_path, GOOD))
    assert len(w.segments) == 8 and len(w.reflectors) == 2 and w.reflectors[1].diameter_m == 0.1
    out = save_world(w, tmp_path / "again.yaml")
    w2 = load_world_file(out)
    assert np.array_equal(w.segments, w2.segments)
    assert w.reflectors == w2.reflectors and w.start_pose == w2.start_pose
    assert dump_world(w2) == dump_world(w)


@pytest.mark.parametrize(
    ("text", "line", "field"),
    [
        (GOOD.replace("reflex_world: 1", "reflex_world: 7"), 1, "reflex_world"),
        (GOOD.replace("    reflex_world: 1\n", ""), 1, "reflex_world"),
        (GOOD.replace("name: t", "name: 'bad name'"), 2, "name"),
        (GOOD.replace("[1, -1], [1, 1]", "[1, -1], [1, oops]"), 5, "walls[0][2][1]"),
        (GOOD.replace("[0.9, 0.9]", "[0.9]"), 9, "reflectors[0]"),
        (GOOD.replace("diameter_m: 0.1", "diameter_m: -2"), 10, "reflectors[1].diameter_m"),
        (
            GOOD.replace("rect: [0.2, 0.2, 0.4, 0.4]", "rect: [0.4, 0.2, 0.2, 0.4]"),
            7,
            "obstacles[0].rect",
        ),
        (GOOD.replace("start: {x_m: 0, y_m: 0}", "start: {x_m: 0}"), 3, "start.y_m"),
        (GOOD + "    wals: []\n", 11, "wals"),
        (GOOD.replace("[1, 1], [-1, 1]", "[1, 1], [1, 1]"), 5, "walls[0][3]"),
        (GOOD.replace("[-1, 1], [-1, -1]]", "[-1, 1], [-1, -1]"), 6, "yaml"),
        (GOOD.replace("{x_m: 0, y_m: 0}", "{x_m: .inf, y_m: 0}"), 3, "start.x_m"),
    ],
)
def test_bad_world_files_name_the_file_line_and_field(tmp_path, text, line, field):
    path = write(tmp_path, text)
    with pytest.raises(WorldFormatError) as info:
        load_world_file(path)
    err = info.value
    assert err.path == str(path) and err.field == field
    assert err.line == line
    assert str(err).startswith(f"{path}:{line}: {field}: ")


def test_empty_world_file(tmp_path):
    with pytest.raises(WorldFormatError, match="empty"):
        load_world_file(write(tmp_path, ""))


def test_a_pose_heading_in_radians_and_not_both(tmp_path):
    from reflex_gym.world.format import WorldFormatError, load_world_file

    text = (
        "reflex_world: 1\nname: r\nstart: {x_m: 0.5, y_m: 0.5, heading_rad: 0.25}\n"
        "walls:\n  - [[0, 0], [3, 0], [3, 3], [0, 3], [0, 0]]\n"
    )
    path = tmp_path / "w.yaml"
    path.write_text(text)
    assert load_world_file(path).start_pose.heading_rad == 0.25
    path.write_text(text.replace("heading_rad: 0.25", "heading_deg: 10, heading_rad: 0.25"))
    with pytest.raises(WorldFormatError, match=r"w.yaml:3: start: .*not both"):
        load_world_file(path)
