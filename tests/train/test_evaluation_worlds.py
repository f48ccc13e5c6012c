"""``reflex evaluate --worlds``: world files and ROS maps, a folder meaning every map in it."""

import csv
from pathlib import Path

import pytest

from reflex_gym.apps.cli import main
from reflex_gym.train.evaluation import NOTHING_LEFT, worlds_from_paths

MAPS = Path(__file__).resolve().parents[2] / "bench" / "maps"


def test_a_folder_stands_for_every_map_under_it():
    worlds = worlds_from_paths([MAPS])
    assert [w.name for w in worlds] == ["bookstore", "map_office_raw"]
    assert all(not w.reflectors for w in worlds)  # fast fidelity: none placed
    assert all(len(w.segments) > 1000 for w in worlds)


def test_missing_paths_and_empty_folders_are_named(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"nowhere\.yaml"):
        worlds_from_paths([tmp_path / "nowhere.yaml"])
    with pytest.raises(FileNotFoundError, match=r"no \.yaml world or map"):
        worlds_from_paths([tmp_path])


def test_evaluate_on_a_real_map_from_the_command_line(tmp_path, capsys):
    out = tmp_path / "eval"
    code = main(
        ["evaluate", "frontier", "--worlds", str(MAPS / "aws_bookstore" / "bookstore.yaml"),
         "--max-steps", "3", "--out", str(out)]
    )  # fmt: skip
    assert code == 0
    assert "ended: nothing left / step limit" in capsys.readouterr().out
    rows = list(csv.DictReader(open(out / "episodes.csv")))
    assert [r["world"] for r in rows] == ["bookstore"]
    assert rows[0]["max_steps"] == "3" and rows[0]["end"] in ("step limit", NOTHING_LEFT)
    assert "at most 3 steps" in (out / "evaluation.md").read_text()


def test_labels_progress_every_world_panel_and_the_tables_explained(tmp_path, capsys):
    import cv2

    out = tmp_path / "eval"
    code = main(
        ["evaluate", "near=frontier", "wander=random", "--worlds", str(MAPS), "--max-steps", "2",
         "--out", str(out)]
    )  # fmt: skip
    assert code == 0
    captured = capsys.readouterr()
    assert "evaluating near, wander on 2 worlds (4 episodes)" in captured.err
    assert "4/4 episodes" in captured.err and "last: wander on map_office_raw" in captured.err
    rows = list(csv.DictReader(open(out / "episodes.csv")))
    assert sorted({r["agent"] for r in rows}) == ["near", "wander"]
    md = (out / "evaluation.md").read_text()
    assert "| near |" in md and "as infinitely long" in md and "inverted_cdf" in md
    # every world has a panel: two rows (worlds) of two columns (agents)
    img = cv2.imread(str(out / "trajectories.png"))
    assert img.shape[0] > 1.5 * 90 * 2.4 and img.shape[1] >= 2 * 90 * 2.4 * 0.9


def test_a_label_given_twice_or_empty_is_refused(tmp_path, capsys):
    args = ["--worlds", str(MAPS), "--max-steps", "1", "--out", str(tmp_path)]
    assert main(["evaluate", "frontier", "frontier", *args]) == 2
    assert "agent label 'frontier' is given twice" in capsys.readouterr().err
    assert main(["evaluate", "x=", *args]) == 2
    assert "give NAME=AGENT" in capsys.readouterr().err


def test_an_agent_with_several_runs_and_the_aggregate_table(tmp_path, capsys):
    out = tmp_path / "eval"
    code = main(
        ["evaluate", "near=frontier", "seeds=random,random", "--worlds", str(MAPS),
         "--max-steps", "2", "--baseline", "near", "--out", str(out)]
    )  # fmt: skip
    assert code == 0
    assert "on 2 worlds (6 episodes)" in capsys.readouterr().err
    rows = list(csv.DictReader(open(out / "episodes.csv")))
    assert sorted((r["agent"], r["run"]) for r in rows) == [
        ("near", "0"), ("near", "0"), ("seeds", "0"), ("seeds", "0"), ("seeds", "1"), ("seeds", "1")
    ]  # fmt: skip
    md = (out / "evaluation.md").read_text()
    assert "Interquartile mean over worlds x runs" in md and "| T95 m / near |" in md
    summary = {r["agent"]: r for r in csv.DictReader(open(out / "evaluation.csv"))}
    assert summary["seeds"]["runs"] == "2" and summary["near"]["runs"] == "1"
    cov = [float(summary["near"][f"IQM coverage{s}"]) for s in ("", " low", " high")]
    assert 0.0 < cov[1] <= cov[0] <= cov[2] <= 1.0
    # the baseline compared with itself
    assert summary["near"]["T95_m ratio"] in ("1.0", "nan")


def test_an_unknown_baseline_is_refused(tmp_path, capsys):
    args = ["--worlds", str(MAPS), "--max-steps", "1", "--out", str(tmp_path)]
    assert main(["evaluate", "frontier", "--baseline", "reference", *args]) == 2
    assert "--baseline 'reference': not among the agents frontier" in capsys.readouterr().err
    assert main(["evaluate", "x=random,,random", *args]) == 2
    assert "an empty model path between commas" in capsys.readouterr().err


def test_evaluate_maps_with_the_rule_it_is_given():
    from reflex_gym.agents import NearestFrontierAgent
    from reflex_gym.train.evaluation import evaluate
    from reflex_gym.world.load import load_world

    world = load_world("thesis-room")
    maps = {}
    for rule in ("thesis", "evidence"):
        result = evaluate(
            {"frontier": NearestFrontierAgent()}, "x", None, worlds=[world], max_steps=2,
            map_rule=rule,
        )  # fmt: skip
        (episode,) = result["episodes"]["frontier"]
        maps[rule] = episode["coverage"]
    # the two rules map the same scans differently, so the searched area differs
    assert maps["evidence"] != maps["thesis"]
    with pytest.raises(ValueError, match="map_rule"):
        evaluate({"frontier": NearestFrontierAgent()}, "x", None, worlds=[world], map_rule="x")
