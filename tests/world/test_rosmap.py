import cv2
import numpy as np
import pytest

from reflex_gym.geometry import Pose2D
from reflex_gym.mapping.map_files import MapFormatError, read_map_server_yaml
from reflex_gym.sim.s300 import S300NoiseModel, SimulatedS300
from reflex_gym.world.load import load_world
from reflex_gym.world.placement import evaluate_placement
from reflex_gym.world.raster import rasterize_world
from reflex_gym.world.rosmap import world_from_ros_map


def write_ros_map(tmp_path, extra="", negate=0, name="floor"):
    """A 6 m x 4 m room at 5 cm with a pillar, drawn as a map_server trinary PGM."""
    h, w = 100, 140  # 5 m x 7 m image
    img = np.full((h, w), 205, np.uint8)  # unknown outside
    img[10:90, 10:130] = 254  # free room, rows 10..89 (top-first), columns 10..129
    img[10:90, 10] = img[10:90, 129] = 0
    img[10, 10:130] = img[89, 10:130] = 0
    img[45:55, 60:70] = 0  # a 0.5 m pillar
    if negate:
        img = 255 - img
    cv2.imwrite(str(tmp_path / f"{name}.pgm"), img)
    (tmp_path / f"{name}.yaml").write_text(
        f"image: {name}.pgm\nresolution: 0.05\norigin: [-1.0, -2.0, 0.0]\nnegate: {negate}\n"
        f"occupied_thresh: 0.65\nfree_thresh: 0.196\n{extra}"
    )
    return tmp_path / f"{name}.yaml"


def test_ros_map_reads_map_server_semantics(tmp_path):
    m = read_map_server_yaml(write_ros_map(tmp_path))
    assert m.occupied.shape == (100, 140)
    # image row 10 (top-first) is row 89 from the bottom
    assert m.occupied[89, 50] and m.free[88, 50] and m.unknown[95, 50]
    n = read_map_server_yaml(write_ros_map(tmp_path / ".." / tmp_path.name, negate=1, name="neg"))
    assert np.array_equal(n.occupied, m.occupied) and np.array_equal(n.free, m.free)


def test_ros_map_world_ray_casts_exact_pixel_walls(tmp_path):
    extra = "reflex:\n  start: {x_m: 1.0, y_m: 0.5, heading_deg: 0}\n  reflectors: [[0.0, 0.0], [3.0, 1.4]]\n"
    world = load_world(write_ros_map(tmp_path, extra))
    assert world.start_pose == Pose2D(1.0, 0.5, 0.0) and len(world.reflectors) == 2
    sensor = SimulatedS300(world, noise=S300NoiseModel.noiseless())
    scan = sensor.scan_at(world.start_pose)
    # ahead (+x): the pillar, image columns 60..69 and rows 45..54 from the bottom, starts at
    # x = -1 + 60 * 0.05 = 2.0 m and spans y 0.25 .. 0.75 m
    assert scan.ranges_m[270] == pytest.approx(1.0)
    # left (+y): the wall in image row 10 from the top = row 89 from the bottom, whose lower
    # edge is y = -2 + 89 * 0.05 = 2.45 m
    assert scan.ranges_m[450] == pytest.approx(2.45 - 0.5)
    # right (-y): the wall in row 10 from the bottom, upper edge y = -2 + 11 * 0.05 = -1.45 m
    assert scan.ranges_m[90] == pytest.approx(0.5 + 1.45)


def test_ros_map_without_reflectors_gets_them_placed(tmp_path):
    world = world_from_ros_map(write_ros_map(tmp_path))
    assert len(world.reflectors) >= 3
    assert evaluate_placement(world).ok
    raster = rasterize_world(world)
    assert raster.is_free_point(world.start_pose.x_m, world.start_pose.y_m, 0.3)


@pytest.mark.parametrize(
    ("replace", "message"),
    [
        (("image: floor.pgm\n", ""), "image: missing"),
        (("origin: [-1.0, -2.0, 0.0]", "origin: [-1.0, -2.0, 0.5]"), "yaw 0.5 is not supported"),
        (("resolution: 0.05", "resolution: -1"), "resolution: must be > 0"),
        (("free_thresh: 0.196", "free_thresh: 0.9"), "free_thresh"),
        (("image: floor.pgm", "image: missing.pgm"), "cannot read"),
    ],
)
def test_bad_ros_maps(tmp_path, replace, message):
    y = write_ros_map(tmp_path)
    y.write_text(y.read_text().replace(*replace))
    with pytest.raises(MapFormatError, match=message):
        world_from_ros_map(y)


def test_truncated_pgm_names_the_byte(tmp_path):
    y = write_ros_map(tmp_path)
    pgm = tmp_path / "floor.pgm"
    pgm.write_bytes(pgm.read_bytes()[:-100])
    with pytest.raises(MapFormatError, match="expected 14000 bytes"):
        read_map_server_yaml(y)
