"""The hardware backend against the real firmware in simavr, and a rehearsal of
``reflex deploy`` (firmware in simavr + emulated S300 + a simulated robot)."""

import json

from reflex_gym.apps.cli import main

from ..helpers import needs_firmware


@needs_firmware
def test_rehearsal_of_deploy_explores_with_the_firmware_moving_the_robot(tmp_path, capsys):
    out = tmp_path / "reh"
    code = main(
        [
            "rehearse",
            "--world",
            "thesis-room",
            "--max-steps",
            "1",
            "--stop-s",
            "0.5",
            "--out",
            str(out),
            "--log",
            str(tmp_path / "reh.mcap"),
        ]
    )
    assert code == 0
    printed = capsys.readouterr().out
    summary = json.loads((out / "summary.json").read_text())
    assert summary["steps"] == 1 and summary["collisions"] == 0
    assert summary["path_length_m"] > 3.0  # the look-around and one move were driven
    # the localized pose at the end agrees with where the simulated robot really is
    last = printed.strip().splitlines()
    end_line = next(line for line in last if line.startswith("the simulated robot ended"))
    x_true = float(end_line.split("x ")[1].split(" m")[0])
    rows = (out / "steps.csv").read_text().strip().splitlines()
    x_loc = float(rows[-1].split(",")[1])
    assert abs(x_true - x_loc) < 0.5  # robot centre (true) vs localized centre, m
    assert (out / "map.png").exists() and (out / "trajectory.png").exists()
    # the flight log holds the raw S300 bytes and every base command, and replays the map
    from reflex_gym.apps.flight_recorder import log_info

    topics = log_info(tmp_path / "reh.mcap")["topics"]
    assert topics["/s300/raw"]["messages"] > 100 and topics["/reflex/base"]["messages"] > 10
    assert topics["/reflex/localization"]["messages"] == topics["/reflex/scan"]["messages"]
    assert main(["replay", str(tmp_path / "reh.mcap"), "--out", str(tmp_path / "rep")]) == 0
    assert (out / "map.pgm").read_bytes() == (tmp_path / "rep" / "map.pgm").read_bytes()
    assert (out / "steps.csv").read_text() == (tmp_path / "rep" / "steps.csv").read_text()


def test_deploy_with_a_missing_port_says_which(tmp_path, capsys):
    code = main(["deploy", "--lidar", str(tmp_path / "s300"), "--base", str(tmp_path / "uno"),
                 "--area", "30", "--out", str(tmp_path / "out")])  # fmt: skip
    assert code == 2
    assert "uno: cannot open" in capsys.readouterr().err


def test_rehearse_before_the_firmware_is_built_says_how_to_build_it(tmp_path, capsys, monkeypatch):
    import reflex_gym.hardware.arduino.simavr as simavr

    monkeypatch.setattr(simavr, "firmware_built", lambda: False)
    assert main(["rehearse", "--world", "thesis-room", "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("reflex: error: the firmware is not built") and "make firmware" in err
    assert "Traceback" not in err


@needs_firmware
def test_a_fresh_clone_rehearses_with_nothing_compiled_yet(tmp_path):
    """Regression: with numba's cache empty, the emulator's first scans compiled the ray
    caster for longer than the scanner timeout and the first rehearsal failed. An empty
    cache folder stands for a fresh clone."""
    import os
    import subprocess
    import sys

    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba-cache")}
    done = subprocess.run(
        [sys.executable, "-m", "reflex_gym.apps", "rehearse", "--max-steps", "1",
         "--stop-s", "0.5", "--out", str(tmp_path / "reh")],
        capture_output=True, text=True, env=env, timeout=600,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-3000:]
    assert "no valid S300 telegram" not in done.stderr + done.stdout
    summary = json.loads((tmp_path / "reh" / "summary.json").read_text())
    assert summary["steps"] == 1 and summary["collisions"] == 0
    end = next(x for x in done.stdout.splitlines() if x.startswith("the simulated robot ended"))
    x_true = float(end.split("x ")[1].split(" m")[0])
    x_loc = float(
        (tmp_path / "reh" / "steps.csv").read_text().strip().splitlines()[-1].split(",")[1]
    )
    assert abs(x_true - x_loc) < 0.5
