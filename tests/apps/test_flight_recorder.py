"""The flight recorder: ``--log run.mcap`` and ``reflex replay``."""

import json

import pytest

from reflex_gym.agents import ColourSequenceAgent
from reflex_gym.apps.cli import main
from reflex_gym.apps.explore_job import run_exploration
from reflex_gym.apps.flight_recorder import FlightRecorder, log_info, replay
from reflex_gym.envs.explore import ExploreEnv

from ..helpers import InterruptedAgent


def _explore_and_replay(tmp_path, capsys, *options):
    run, log, rep = tmp_path / "run", tmp_path / "run.mcap", tmp_path / "rep"
    assert main(["explore", *options, "--out", str(run), "--log", str(log)]) == 0
    assert main(["replay", str(log), "--out", str(rep)]) == 0
    printed = capsys.readouterr().out
    return run, log, rep, printed


def test_a_fast_run_replays_to_the_same_map_and_step_table(tmp_path, capsys):
    run, log, rep, printed = _explore_and_replay(
        tmp_path, capsys, "--world", "thesis-corridor", "--fidelity", "fast", "--agent", "frontier"
    )
    assert (run / "map.pgm").read_bytes() == (rep / "map.pgm").read_bytes()
    assert (run / "steps.csv").read_text() == (rep / "steps.csv").read_text()
    assert "poses that differ from the run's: 0" in printed
    summary = json.loads((run / "summary.json").read_text())
    info = log_info(log)
    assert info["messages"] == sum(summary["log"]["messages"].values())
    assert info["topics"]["/reflex/step"]["messages"] == summary["steps"] + 1
    assert info["topics"]["/map"]["messages"] == summary["steps"] + 2  # every step, and the end
    for topic in ("/reflex/run", "/reflex/scan", "/scan", "/reflex/sensing", "/reflex/base"):
        assert info["topics"][topic]["messages"] > 0, topic
    # a finished file: the mcap library's indexed reader sees the same counts in its summary
    from mcap.reader import make_reader

    with open(log, "rb") as f:
        stats = make_reader(f).get_summary().statistics
    assert stats.message_count == info["messages"]
    assert main(["replay", str(log), "--info"]) == 0
    listing = capsys.readouterr().out
    assert (
        f"{info['messages']} messages" in listing
        and "/scan" in listing
        and "foxglove.LaserScan" in listing
    )


def test_a_full_fidelity_run_replays_its_localization_exactly(tmp_path, capsys):
    run, log, rep, printed = _explore_and_replay(
        tmp_path, capsys, "--world", "thesis-room", "--fidelity", "full", "--max-steps", "1"
    )
    assert "poses that differ from the run's: 0" in printed
    assert (run / "map.pgm").read_bytes() == (rep / "map.pgm").read_bytes()
    assert (run / "steps.csv").read_text() == (rep / "steps.csv").read_text()
    result = json.loads((rep / "replay.json").read_text())
    assert result["localizations"] == result["scans"] > 300  # every scan localized
    assert result["pose_mismatches"] == 0 and result["map_updates"] > 100
    assert log_info(log)["topics"]["/reflex/localization"]["messages"] == result["scans"]


def test_a_log_cut_short_or_ended_by_ctrl_c_is_readable_up_to_its_last_message(tmp_path):
    env = ExploreEnv("thesis-corridor", fidelity="fast", render_mode="rgb_array")
    log = tmp_path / "run.mcap"
    summary = run_exploration(
        env, InterruptedAgent(), tmp_path / "run", seed=0, recorder=FlightRecorder(log)
    )
    assert summary["stopped"] == "interrupted (Ctrl-C)"
    result = replay(log)
    assert len(result.steps) == 2 and result.scans > 10
    assert (result.grid.cells == env.system.grid.cells).all()
    # a process killed outright leaves a file without its end: what it holds still reads
    data = log.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: int(len(data) * 0.6)])
    info = log_info(cut)
    assert 0 < info["messages"] < log_info(log)["messages"]


def test_replay_refuses_what_is_not_a_flight_log(tmp_path, capsys):
    bad = tmp_path / "x.mcap"
    bad.write_bytes(b"not an mcap file at all")
    assert main(["replay", str(bad)]) == 2
    err = capsys.readouterr().err
    assert f"{bad}: not an MCAP log" in err and "Traceback" not in err
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    assert main(["replay", str(empty), "--info"]) == 2
    assert f"{empty}: not an MCAP log" in capsys.readouterr().err
    assert main(["replay", str(tmp_path / "missing.mcap")]) == 2
    assert "cannot read" in capsys.readouterr().err


@pytest.mark.parametrize("topic", ["/reflex/run"])
def test_the_run_facts_come_first(tmp_path, topic):
    log = tmp_path / "r.mcap"
    env = ExploreEnv("thesis-room", fidelity="fast", render_mode="rgb_array")
    run_exploration(env, ColourSequenceAgent(), None, max_steps=1, recorder=FlightRecorder(log),
                    run_facts={"world": "thesis-room"})  # fmt: skip
    from reflex_gym.apps.flight_recorder import _messages

    first_topic, first, _ = next(iter(_messages(log)))
    assert first_topic == topic and first["fidelity"] == "fast" and first["world"] == "thesis-room"
    assert first["map_size_cells"] == env.map_size_cells


def test_a_lost_port_ends_the_log_complete_and_keeps_the_map(tmp_path):
    class PortLostAgent(ColourSequenceAgent):
        def decide(self, view, memory):
            if len(self.decision_times_s) >= 1:
                raise ConnectionError("/dev/ttyUSB0: the port is gone")
            return super().decide(view, memory)

    env = ExploreEnv("thesis-corridor", fidelity="fast", render_mode="rgb_array")
    log = tmp_path / "run.mcap"
    with pytest.raises(ConnectionError, match="the port is gone"):
        run_exploration(
            env, PortLostAgent(), tmp_path / "run", seed=0, recorder=FlightRecorder(log)
        )
    from mcap.reader import make_reader

    with open(log, "rb") as f:  # finished: the indexed reader finds its summary
        assert make_reader(f).get_summary().statistics.message_count == log_info(log)["messages"]
    result = replay(log)
    assert len(result.steps) == 2
    assert (result.grid.cells == env.system.grid.cells).all()
    assert (tmp_path / "run" / "map.pgm").exists()


def test_a_kinematic_run_replays_to_the_same_map(tmp_path, capsys):
    run, _log, rep, printed = _explore_and_replay(
        tmp_path, capsys, "--world", "thesis-room", "--fidelity", "kinematic", "--agent", "frontier"
    )
    assert (run / "map.pgm").read_bytes() == (rep / "map.pgm").read_bytes()
    assert (run / "steps.csv").read_text() == (rep / "steps.csv").read_text()
    assert "poses that differ from the run's: 0" in printed


def test_raw_scanner_bytes_logged_before_the_run_facts_still_replay(tmp_path):
    # on the robot the S300's reader thread logs raw bytes from the moment the port is
    # open, which under load can be before the run's first message: replay skips what it
    # does not read (it refused such a log: "does not start with /reflex/run"), and still
    # refuses a log whose scans come before the run facts, naming the topic
    from reflex_gym.apps.flight_recorder import LogError

    log = tmp_path / "r.mcap"
    env = ExploreEnv("thesis-room", fidelity="fast", render_mode="rgb_array")
    recorder = FlightRecorder(log)
    recorder.raw_s300(b"\x00\x00\x00\x00", 0.0)
    run_exploration(env, ColourSequenceAgent(), None, max_steps=1, recorder=recorder)
    result = replay(log)
    assert result.map_updates > 0 and len(result.steps) == 2  # the look-around and one step
    assert (result.grid.cells == env.system.grid.cells).all()
    bad = tmp_path / "bad.mcap"
    recorder = FlightRecorder(bad)

    recorder.write("/reflex/scan", {"index": 0}, 0.0)  # a scan before the run facts
    recorder.close()
    with pytest.raises(LogError, match=r"/reflex/scan comes before /reflex/run"):
        replay(bad)
