import json

import cv2
import numpy as np
import pytest

from reflex_gym.apps.cli import main
from reflex_gym.scan import Scan


def test_world_list(capsys):
    assert main(["world", "list"]) == 0
    out = capsys.readouterr().out
    for name in ("thesis-corridor", "thesis-room", "thesis-obstacles", "thesis-localization"):
        assert name in out
    assert "(default)" in out


def test_world_show_draws_walls_and_reflectors(tmp_path, capsys):
    out = tmp_path / "w.png"
    assert main(["world", "show", "thesis-room", "--out", str(out)]) == 0
    img = cv2.imread(str(out))
    assert img.shape[0] > 300 and img.shape[1] > 500
    black = (img.sum(axis=2) == 0).sum()
    blue = ((img[..., 0] == 200) & (img[..., 1] == 80) & (img[..., 2] == 0)).sum()
    assert black > 1000 and blue > 9 * 20  # walls and nine reflector discs
    assert "9 reflectors" in capsys.readouterr().out


def test_scan_reports_reflector_groups_and_writes_words(tmp_path, capsys):
    words = tmp_path / "scan.bin"
    rc = main(
        [
            "scan",
            "thesis-obstacles",
            "--pose",
            "3.58",
            "0.13",
            "0",
            "--out",
            str(tmp_path / "s.png"),
            "--noiseless",
            "--words",
            str(words),
        ]
    )
    assert rc == 0
    out = capsys.readouterr().out
    assert "groups of reflector beams" in out
    scan = Scan.from_bytes(words.read_bytes())
    n_groups = int(out.split(" groups of reflector beams")[0].split("\n")[-1])
    runs = np.flatnonzero(np.diff(np.concatenate([[0], scan.reflector.astype(int), [0]])))
    assert n_groups == len(runs) // 2 >= 3
    assert (tmp_path / "s.png").stat().st_size > 10_000


def test_bad_world_file_exits_2_with_file_and_line(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text(
        "reflex_world: 1\nname: x\nstart: {x_m: 0, y_m: 0}\nwalls:\n  - [[0, 0], [1, nope]]\n"
    )
    assert main(["world", "show", str(bad), "--out", str(tmp_path / "x.png")]) == 2
    err = capsys.readouterr().err
    assert f"{bad}:5: walls[0][1][1]: expected a number" in err


def test_bad_pose_exits_2(tmp_path, capsys):
    assert (
        main(["scan", "thesis-room", "--pose", "nan", "0", "0", "--out", str(tmp_path / "x.png")])
        == 2
    )
    assert "finite" in capsys.readouterr().err


def test_generate_writes_a_loadable_world(tmp_path):
    out = tmp_path / "g.yaml"
    assert main(["world", "generate", "--kind", "corridor", "--seed", "3", "--out", str(out)]) == 0
    assert main(["world", "check", str(out)]) == 0


def test_map_job_on_the_default_world(tmp_path, capsys):
    assert main(["map", "--out", str(tmp_path)]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["world"] == "thesis-corridor"
    assert summary["searched_fraction"] > 0.85
    assert summary["occupied_precision"] > 0.95
    for name in ("map.png", "map.pgm", "map.yaml", "scans.png", "world.png"):
        assert (tmp_path / name).stat().st_size > 0
    img = cv2.imread(str(tmp_path / "map.png"), cv2.IMREAD_UNCHANGED)
    assert img.shape == (800, 800) and set(np.unique(img)) == {0, 128, 255}


@pytest.mark.parametrize("argv", [["world"], ["scan", "thesis-room"]])
def test_usage_errors(argv, capsys):
    assert main(argv) == 2
    assert "usage: reflex" in capsys.readouterr().err


def test_localize_prints_the_thesis_table(capsys):
    assert main(["localize", "--repetitions", "3"]) == 0
    out = capsys.readouterr().out
    lines = out.splitlines()
    rows = [ln for ln in lines if ln[:1].isdigit()]
    assert len(rows) == 6  # the six target points of Table 4.1
    assert rows[0].split("|")[0].split()[1:] == ["(", "0.0,", "300.0,", "0.0)"]
    rmse = {
        ln.split()[0]: ln.split()
        for ln in lines
        if ln.startswith(("thesis method", "default (wls)"))
    }
    thesis_x, default_x = float(rmse["thesis"][2]), float(rmse["default"][2])
    assert default_x < thesis_x and default_x < 0.6
