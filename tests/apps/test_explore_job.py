import csv
import json

import numpy as np
import pytest

from reflex_gym.agents import ColourSequenceAgent
from reflex_gym.apps.cli import main
from reflex_gym.apps.explore_job import run_exploration
from reflex_gym.envs.explore import ExploreEnv
from reflex_gym.mapping.map_files import load_map_server

from ..helpers import InterruptedAgent


def test_reflex_explore_writes_every_output_and_prints_the_step_table(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(
        [
            "explore",
            "--world",
            "thesis-room",
            "--fidelity",
            "fast",
            "--out",
            str(out),
            "--max-steps",
            "4",
        ]
    )
    assert code == 0
    printed = capsys.readouterr().out
    assert "step  pose x, y (m), heading (deg)" in printed and "stopped:" in printed
    summary = json.loads((out / "summary.json").read_text())
    for name in (
        "steps.csv",
        "map.png",
        "map.pgm",
        "map.yaml",
        "trajectory.png",
        "map_vs_truth.png",
        "explore.mp4",
    ):
        assert (out / name).stat().st_size > 100, name
    rows = list(csv.DictReader(open(out / "steps.csv")))
    assert len(rows) == summary["steps"] + 1 and rows[0]["step"] == "0"
    assert len(list((out / "steps").glob("step-*.png"))) == len(rows)
    assert summary["map_closed"] and summary["coverage"] >= 0.95 and summary["collisions"] == 0
    # the written map is the explored one
    grid = load_map_server(out / "map.yaml")
    assert (grid.cells == 255).sum() * 0.05**2 == pytest.approx(summary["searched_m2"], rel=0.05)
    assert f"steps {summary['steps']}" in printed


def test_ctrl_c_stops_cleanly_and_keeps_what_was_written(tmp_path):
    env = ExploreEnv("thesis-corridor", fidelity="fast", render_mode="rgb_array")
    summary = run_exploration(env, InterruptedAgent(), tmp_path, seed=0)
    assert summary["stopped"] == "interrupted (Ctrl-C)" and summary["steps"] == 1
    rows = list(csv.DictReader(open(tmp_path / "steps.csv")))
    assert [r["step"] for r in rows] == ["0", "1"]
    assert (tmp_path / "map.png").exists() and (tmp_path / "summary.json").exists()
    assert (tmp_path / "trajectory.png").exists()


def test_explore_refuses_unknown_worlds_and_unreadable_models(tmp_path, capsys):
    assert main(["explore", "--world", "nowhere", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "thesis-corridor" in err  # lists the available worlds
    bad = tmp_path / "model.zip"
    bad.write_bytes(b"not a zip")
    assert main(["explore", "--agent", str(bad), "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert str(bad) in err
    assert main(["explore", "--agent", str(tmp_path / "missing.zip"), "--out", str(tmp_path)]) == 2
    assert "missing.zip" in capsys.readouterr().err


def test_run_exploration_needs_rgb_array():
    with pytest.raises(ValueError, match="rgb_array"):
        run_exploration(ExploreEnv("thesis-room", fidelity="fast"), ColourSequenceAgent(), None)


def test_map_vs_truth_marks_false_free_cells_red():
    from reflex_gym.render import map_vs_truth_image

    truth = np.full((10, 10), 255, np.uint8)
    truth[:, 5] = 0
    cells = truth.copy()
    cells[3, 5] = 255  # a hole in the wall
    img = map_vs_truth_image(cells, truth, scale=1)
    diff = img[28:, 2 * (10 + 12) :]
    red = (diff[..., 2] > 200) & (diff[..., 0] < 50)
    assert red.sum() == 1 and red[9 - 3, 5]


def test_ctrl_c_during_the_look_around_keeps_the_map_the_table_and_the_summary(
    tmp_path, monkeypatch
):
    from reflex_gym.motion.sensing import SensingClock

    scan = SensingClock.scan

    def scan_then_interrupt(self):
        if self.scans_taken >= 8:  # part of the way round (fast fidelity: 18 scans)
            raise KeyboardInterrupt
        return scan(self)

    monkeypatch.setattr(SensingClock, "scan", scan_then_interrupt)
    env = ExploreEnv("thesis-corridor", fidelity="fast", render_mode="rgb_array")
    summary = run_exploration(env, ColourSequenceAgent(), tmp_path, seed=0)
    assert summary["stopped"] == "interrupted (Ctrl-C) during the look-around"
    assert summary["steps"] == 0 and 0 < summary["searched_m2"]
    assert json.loads((tmp_path / "summary.json").read_text())["stopped"] == summary["stopped"]
    assert (tmp_path / "steps.csv").read_text().startswith("step,x_m,")
    grid = load_map_server(tmp_path / "map.yaml")
    assert (grid.cells == 255).sum() * 0.05**2 == pytest.approx(summary["searched_m2"], rel=0.05)
    assert (tmp_path / "trajectory.png").exists() and (tmp_path / "map_vs_truth.png").exists()


def test_sigterm_stops_a_run_as_ctrl_c_does(tmp_path):
    import os
    import signal
    import subprocess
    import sys

    proc = subprocess.Popen(
        [sys.executable, "-m", "reflex_gym.apps", "explore", "--world", "thesis-corridor",
         "--fidelity", "fast", "--agent", "frontier", "--out", str(tmp_path)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        for line in proc.stdout:
            if line.strip().startswith("0 "):  # the look-around's row: the run is under way
                break
        os.kill(proc.pid, signal.SIGTERM)
        out, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    assert "stopped: interrupted (SIGTERM)" in out and "Traceback" not in err
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["stopped"] == "interrupted (SIGTERM)"
    assert (tmp_path / "map.pgm").exists()


def test_figures_have_titles_scale_bars_and_legends_and_the_video_is_h264(tmp_path):
    import cv2

    from reflex_gym.apps.explore_job import step_picture

    env = ExploreEnv("thesis-corridor", fidelity="fast", render_mode="rgb_array")
    summary = run_exploration(
        env, ColourSequenceAgent(), tmp_path, seed=0, max_steps=2,
        run_facts={"world": "thesis-corridor", "agent": "reference"},
    )  # fmt: skip
    raw = env.render()
    step = cv2.imread(str(tmp_path / "steps" / "step-02.png"))
    # a title band above the env's picture and a legend and scale bar below it
    assert step.shape[0] > raw.shape[0] + 60
    top = step[:20, :200]
    assert (top < 100).any()  # dark title text on white
    body = step[44 : 44 + raw.shape[0], : raw.shape[1], ::-1]
    assert (body == raw).all()  # the picture itself is unchanged
    # the target of a reached step stays visible (green square drawn over the robot)
    green = (raw[..., 0] == 0) & (raw[..., 1] == 170) & (raw[..., 2] == 0)
    assert green.sum() > 20
    fig = step_picture(env, "w, a", 2, None)
    assert fig.shape[1] >= raw.shape[1]
    # the cropped map holds the known area only, in the map's three values
    full = cv2.imread(str(tmp_path / "map.png"), cv2.IMREAD_UNCHANGED)
    crop = cv2.imread(str(tmp_path / "map-cropped.png"), cv2.IMREAD_UNCHANGED)
    assert full.shape == (env.map_size_cells, env.map_size_cells)
    assert crop.shape[0] < full.shape[0] and crop.shape[1] < full.shape[1]
    assert set(np.unique(crop)) == {0, 128, 255}
    assert (crop == 255).sum() == (full == 255).sum()  # every free cell is inside the crop
    assert "map-cropped.png" in summary["files"]
    # the video: H.264 in an MP4 that browsers play (the avc1 sample entry, faststart moov)
    data = (tmp_path / "explore.mp4").read_bytes()
    assert b"avc1" in data and data.index(b"moov") < data.index(b"mdat")
    # the robot moves in it: frames along each drive, besides a second on each step's picture
    import imageio_ffmpeg

    from reflex_gym.apps.explore_job import VIDEO_FPS, VIDEO_FRAME_SPACING_M

    n_frames, _ = imageio_ffmpeg.count_frames_and_secs(str(tmp_path / "explore.mp4"))
    held = VIDEO_FPS * (summary["steps"] + 1)
    driven = summary["path_length_m"] - 4.0  # the look-around drives about 4 m, not filmed
    assert n_frames >= held + 0.5 * driven / VIDEO_FRAME_SPACING_M
    mvt = cv2.imread(str(tmp_path / "map_vs_truth.png"))
    assert mvt.shape[0] > 60 and (mvt[:20, :300] < 100).any()


def test_a_sigterm_whose_exception_a_destructor_swallowed_still_stops_the_run(
    tmp_path, monkeypatch
):
    # the handler raises where the main thread is; inside a destructor (numba's compiler
    # freeing LLVM objects on a fresh clone) Python prints "Exception ignored" and goes on:
    # the run went on to its end (CI, test_sigterm_stops_a_run_as_ctrl_c_does, returncode 0)
    import signal

    from reflex_gym.apps.explore_job import terminate_like_ctrl_c

    class SignalledWhileFreed:
        def __del__(self):
            signal.getsignal(signal.SIGTERM)(signal.SIGTERM, None)

    step = ExploreEnv.step

    def step_then_signal(self, action):
        out = step(self, action)
        SignalledWhileFreed()  # freed at once: its exception is printed and ignored
        return out

    monkeypatch.setattr(ExploreEnv, "step", step_then_signal)
    env = ExploreEnv("thesis-corridor", fidelity="fast", render_mode="rgb_array")
    before = signal.getsignal(signal.SIGTERM)
    with terminate_like_ctrl_c():
        summary = run_exploration(env, ColourSequenceAgent(), tmp_path, seed=0)
    assert summary["stopped"] == "interrupted (SIGTERM)"
    assert summary["steps"] == 1  # the step it arrived in was written, then the run stopped
    assert (tmp_path / "map.pgm").exists()
    assert signal.getsignal(signal.SIGTERM) is before  # the previous handler is back
