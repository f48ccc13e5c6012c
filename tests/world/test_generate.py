import math

import numpy as np
import pytest

from reflex_gym.world.generate import WORLD_KINDS, generate_world
from reflex_gym.world.placement import evaluate_placement
from reflex_gym.world.raster import rasterize_world


@pytest.mark.parametrize("kind", WORLD_KINDS)
def test_generator_is_seeded_and_closed(kind):
    a = generate_world(kind, 5)
    b = generate_world(kind, 5)
    assert np.array_equal(a.segments, b.segments) and a.reflectors == b.reflectors
    assert a.start_pose == b.start_pose
    raster = rasterize_world(a)
    fc = raster.free_connected
    assert fc.any() and not (fc[0].any() or fc[-1].any() or fc[:, 0].any() or fc[:, -1].any())
    assert raster.is_free_point(a.start_pose.x_m, a.start_pose.y_m, 0.25)
    report = evaluate_placement(a, raster=raster)
    assert report.ok, report.summary()


def test_generated_worlds_differ_across_seeds():
    names = {generate_world("rooms", s, place=False).segments.tobytes() for s in range(6)}
    assert len(names) == 6


def test_obstacle_world_with_many_segments_stays_connected():
    w = generate_world("obstacles", 0, num_obstacles=50, place=False)
    assert len(w.segments) >= 200
    raster = rasterize_world(w)
    # every obstacle's surroundings are reachable: no free pocket bigger than a cell is cut off
    reach = raster.robot_reachable.sum()
    roomy = (raster.clearance_m >= 0.25) & raster.free_connected
    assert reach >= 0.98 * roomy.sum()


def test_bad_generator_arguments():
    with pytest.raises(ValueError, match="kind"):
        generate_world("maze", 1)
    with pytest.raises(ValueError, match="seed"):
        generate_world("rooms", -1)


@pytest.mark.parametrize("kind", WORLD_KINDS)
def test_generated_start_poses_leave_room_for_the_look_around(kind):
    for seed in range(8):
        world = generate_world(kind, seed, place=False)
        raster = rasterize_world(world)
        s = world.start_pose
        for d in np.arange(0.0, 1.61, 0.1):
            x, y = s.x_m + d * math.cos(s.heading_rad), s.y_m + d * math.sin(s.heading_rad)
            assert raster.is_free_point(x, y, clearance_m=0.3), (world.name, d)


@pytest.mark.parametrize("kind", [*WORLD_KINDS, "building"])
def test_a_generated_world_saved_by_the_cli_is_the_same_world(kind, tmp_path, capsys):
    # `reflex world generate` writes the world the suites and the training draw: read back,
    # the same start pose to the bit (headings no number of degrees gives exactly are
    # written in radians), walls, segments and reflectors, so it explores the same way
    from reflex_gym.apps.cli import main
    from reflex_gym.world.load import load_world

    for seed in (900_004, 900_008, 910_010):
        want = generate_world(kind, seed)
        path = tmp_path / f"{kind}-{seed}.yaml"
        main(["world", "generate", "--kind", kind, "--seed", str(seed), "--out", str(path)])
        got = load_world(path)
        assert got.start_pose == want.start_pose, (seed, got.start_pose, want.start_pose)
        assert np.array_equal(got.segments, want.segments)
        assert [(r.x_m, r.y_m) for r in got.reflectors] == [(r.x_m, r.y_m) for r in want.reflectors]
    capsys.readouterr()


def test_headings_are_written_so_that_they_read_back_exactly():
    from reflex_gym.world.format import exact_degrees, heading_entry

    rng = np.random.default_rng(0)
    kinds = set()
    for h in rng.uniform(-math.pi, math.pi, 2000):
        entry = heading_entry(float(h))
        kinds.add(next(iter(entry)))
        back = (
            math.radians(entry["heading_deg"]) if "heading_deg" in entry else entry["heading_rad"]
        )
        assert back == h
    assert kinds == {"heading_deg", "heading_rad"}  # both occur
    assert exact_degrees(math.pi / 2) == 90.0
