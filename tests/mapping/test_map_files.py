import numpy as np
import pytest
import yaml

from reflex_gym.mapping.map_files import (
    MapFormatError,
    grid_from_image,
    load_map_server,
    load_png,
    read_pgm,
    save_map_server,
    save_png,
)
from reflex_gym.mapping.occupancy import (
    FREE,
    OCCUPIED,
    UNKNOWN,
    OccupancyGrid,
)


def small_grid(**kw):
    return OccupancyGrid(20, 20, 0.1, origin_x_m=0.0, origin_y_m=0.0, **kw)


def test_ros_map_server_files_round_trip(tmp_path):
    g = small_grid()
    g.cells[:] = UNKNOWN
    g.cells[2:5, 3:9] = FREE
    g.cells[0, :] = OCCUPIED
    pgm, yml = save_map_server(g, tmp_path / "m")
    raw = pgm.read_bytes()
    assert raw.startswith(b"P5\n")
    img = read_pgm(pgm)
    assert img.shape == (20, 20) and set(np.unique(img)) == {0, 205, 254}
    assert (img[-1] == 0).all()  # row 0 (lowest y) is the image's last row
    meta = yaml.safe_load(yml.read_text())
    assert set(meta) >= {
        "image",
        "resolution",
        "origin",
        "negate",
        "occupied_thresh",
        "free_thresh",
    }
    assert meta["image"] == "m.pgm" and meta["origin"] == [0.0, 0.0, 0.0] and meta["negate"] == 0
    back = load_map_server(yml)
    assert np.array_equal(back.cells, g.cells)
    assert (back.origin_x_m, back.origin_y_m, back.resolution_m) == (0.0, 0.0, 0.1)


def test_png_round_trip_and_bad_png(tmp_path):
    g = small_grid()
    g.cells[3, 4] = OCCUPIED
    g.cells[5, 6] = FREE
    save_png(g, tmp_path / "m.png")
    back = load_png(tmp_path / "m.png", resolution_m=0.1)
    assert np.array_equal(back.cells, g.cells)
    bad = np.full((4, 4), 128, np.uint8)
    bad[1, 2] = 77
    with pytest.raises(MapFormatError, match=r"row 1, column 2\) has value 77"):
        grid_from_image(bad)
