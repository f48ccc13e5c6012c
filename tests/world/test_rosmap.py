import cv2
import numpy as np
import pytest

from reflex_gym.geometry import Pose2D
from reflex_gym.mapping.map_files import MapFormatError, load_map_server, read_map_server_yaml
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
        (("origin: [-1.0, -2.0, 0.0]", "origin: [-1.0, -2.0]"), r"origin: expected \[x, y, yaw\]"),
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


@pytest.mark.parametrize("kind", ["bgr", "bgra", "grey16"])
def test_colour_and_16_bit_png_maps_read_as_the_grey_map(tmp_path, kind):
    # map_server averages the colour channels; a 16-bit image is scaled to 8 bits first.
    # A colour PNG raised "Invalid integer data type 'f'" (the mean's float dtype).
    m = read_map_server_yaml(write_ros_map(tmp_path))
    grey = cv2.imread(str(tmp_path / "floor.pgm"), cv2.IMREAD_UNCHANGED)
    if kind == "bgr":
        img = cv2.cvtColor(grey, cv2.COLOR_GRAY2BGR)
    elif kind == "bgra":
        img = cv2.cvtColor(grey, cv2.COLOR_GRAY2BGRA)
        img[..., 3] = 7  # the alpha channel is not a colour: it changes nothing
    else:
        img = grey.astype(np.uint16) * 257
    cv2.imwrite(str(tmp_path / "floor.png"), img)
    y = tmp_path / "floor.yaml"
    y.write_text(y.read_text().replace("floor.pgm", "floor.png"))
    c = read_map_server_yaml(y)
    assert np.array_equal(c.occupied, m.occupied) and np.array_equal(c.free, m.free)


def test_float_image_is_refused_with_its_name(tmp_path):
    y = write_ros_map(tmp_path)
    assert cv2.imwrite(str(tmp_path / "floor.tiff"), np.zeros((4, 4), np.float32))
    y.write_text(y.read_text().replace("floor.pgm", "floor.tiff"))
    with pytest.raises(MapFormatError, match=r"floor.tiff holds float32 pixels"):
        read_map_server_yaml(y)


def _plan_on_white(tmp_path, outer_door: bool):
    """A floor plan drawn on white paper: a 6 m x 4 m building (0.1 m walls) in a 10 m x 8 m
    image, the paper round it free; optionally with a 1 m gap in its outer wall."""
    img = np.full((160, 200), 254, np.uint8)
    img[40:120, 40:160] = 0
    img[42:118, 42:158] = 254
    img[40:80, 100:102] = 0  # an inner wall with a door below it
    if outer_door:
        img[118:120, 60:80] = 254
    cv2.imwrite(str(tmp_path / "plan.png"), img)
    (tmp_path / "plan.yaml").write_text(
        "image: plan.png\nresolution: 0.05\norigin: [0.0, 0.0, 0.0]\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\n"
    )
    return tmp_path / "plan.yaml"


def test_default_start_is_inside_a_plan_drawn_on_white(tmp_path):
    # the paper round the building is the largest free region; the start was its pixel
    # farthest from a wall, which ignored the image's edge: a corner of the image, where the
    # body met the world's edge ("overlaps 1 wall or obstacle shape")
    world = world_from_ros_map(_plan_on_white(tmp_path, outer_door=False), place_reflectors=False)
    s = world.start_pose
    assert 2.1 <= s.x_m <= 7.9 and 2.1 <= s.y_m <= 5.9  # inside the building's walls
    raster = rasterize_world(world)
    assert raster.is_free_point(s.x_m, s.y_m, 0.8)


def test_default_start_keeps_off_the_image_edge(tmp_path):
    # open outer door: one region, the paper and the building; the start is the point of
    # it farthest from walls and from the image's edge (the paper is 2 m wide)
    world = world_from_ros_map(_plan_on_white(tmp_path, outer_door=True), place_reflectors=False)
    s = world.start_pose
    edge_m = min(s.x_m, s.y_m, 10.0 - s.x_m, 8.0 - s.y_m)
    assert edge_m >= 0.9
    assert rasterize_world(world).is_free_point(s.x_m, s.y_m, 0.8)


def test_origin_yaw_builds_the_world_in_the_image_frame(tmp_path):
    # a yaw was refused ("not supported (only 0)"); now the world is the image's own frame
    # and the reflex block's coordinates, in the map_server frame, are turned into it
    yaw, ox, oy = 0.5, -1.0, -2.0
    c, s = np.cos(yaw), np.sin(yaw)

    def to_ros(x, y):  # image frame -> map_server frame: R(yaw) (p - o) + o
        return float(c * (x - ox) - s * (y - oy) + ox), float(s * (x - ox) + c * (y - oy) + oy)

    sx, sy = to_ros(1.0, 0.5)
    rx, ry = to_ros(3.0, 1.4)
    extra = (
        f"reflex:\n  start: {{x_m: {sx!r}, y_m: {sy!r}, heading_deg: 40}}\n"
        f"  reflectors: [[{rx!r}, {ry!r}], [{ox}, {oy}]]\n"
    )
    y = write_ros_map(tmp_path, extra)
    y.write_text(y.read_text().replace("origin: [-1.0, -2.0, 0.0]", "origin: [-1.0, -2.0, 0.5]"))
    world = load_world(y)
    assert world.start_pose.x_m == pytest.approx(1.0, abs=1e-12)
    assert world.start_pose.y_m == pytest.approx(0.5, abs=1e-12)
    assert world.start_pose.heading_rad == pytest.approx(np.radians(40) - yaw, abs=1e-12)
    (r0, r1) = world.reflectors
    assert (r0.x_m, r0.y_m) == (pytest.approx(3.0, abs=1e-12), pytest.approx(1.4, abs=1e-12))
    assert (r1.x_m, r1.y_m) == (pytest.approx(ox, abs=1e-12), pytest.approx(oy, abs=1e-12))
    # the walls are the image's pixel edges in its own frame, as without a yaw
    flat = load_world(write_ros_map(tmp_path / ".." / tmp_path.name, name="flat"))
    assert np.array_equal(np.asarray(world.walls), np.asarray(flat.walls))
    assert "turned by -0.5 rad" in world.description


def test_origin_yaw_is_refused_for_an_occupancy_grid(tmp_path):
    y = write_ros_map(tmp_path)
    y.write_text(y.read_text().replace("origin: [-1.0, -2.0, 0.0]", "origin: [-1.0, -2.0, 0.5]"))
    with pytest.raises(MapFormatError, match=r"floor.yaml: origin: yaw 0.5 is not supported"):
        load_map_server(y)
