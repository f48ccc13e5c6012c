"""Every command refuses bad values with a message that names the option, field or file, and
exit code 2; none ends in a traceback."""

import math

import numpy as np
import pytest

from reflex_gym.apps.cli import main

WORLD_OK = """reflex_world: 1
name: ok
start: {x_m: 0.0, y_m: 0.0, heading_deg: 0.0}
walls:
  - [[-1, -1], [9, -1], [9, 5], [-1, 5], [-1, -1]]
"""


def _run(argv, capsys) -> tuple[int, str]:
    try:
        code = main(argv)
    except SystemExit as exc:  # argparse's refusals
        code = exc.code
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return code, err


@pytest.fixture
def a_file(tmp_path):
    f = tmp_path / "afile"
    f.write_text("not a folder")
    return f


OPTION_CASES = [
    (["localize", "--repetitions", "0"], "--repetitions: must be at least 1, got 0"),
    (["localize", "--repetitions", "-1"], "--repetitions: must be at least 1, got -1"),
    (["explore", "--size", "-5"], "--size: must be at least 1, got -5"),
    (["explore", "--resolution", "nan"], "--resolution: 'nan' is not a finite number"),
    (["explore", "--resolution", "0"], "--resolution: must be above 0"),
    (["explore", "--max-steps", "0"], "--max-steps: must be at least 1, got 0"),
    (["explore", "--max-steps", "-1"], "--max-steps: must be at least 1"),
    (["explore", "--max-steps", "2.5"], "--max-steps: '2.5' is not a whole number"),
    (["explore", "--seed", "-1"], "--seed: must be 0 or more"),
    (["explore", "--size", "100000", "--fidelity", "fast"], "map_size_cells must be at most 8192"),
    (
        ["world", "place", "thesis-room", "--count", "0", "--out", "x.yaml"],
        "--count: must be at least 1",
    ),
    (
        ["world", "place", "thesis-room", "--count", "-3", "--out", "x.yaml"],
        "--count: must be at least 1",
    ),
    (["s300", "view", "--port", "loop://", "--baud", "0"], "--baud: must be at least 1, got 0"),
    (["scan", "thesis-room", "--pose", "0", "inf", "0"], "--pose: 'inf' is not a finite number"),
    (["deploy", "--lidar", "a", "--base", "b", "--area", "-2"], "--area: must be above 0"),
    (["rehearse", "--stop-s", "-1"], "--stop-s: must be 0 or more"),
]


@pytest.mark.parametrize(
    ("argv", "message"), OPTION_CASES, ids=[" ".join(c[0]) for c in OPTION_CASES]
)
def test_bad_option_values_are_refused_by_name(argv, message, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, err = _run(argv, capsys)
    assert code == 2 and message in err


@pytest.mark.parametrize(
    "argv",
    [
        ["explore", "--fidelity", "fast", "--max-steps", "1", "--out", "{f}/run"],
        ["world", "show", "thesis-room", "--out", "{f}/world.png"],
        ["s300", "record", "--port", "loop://", "--seconds", "0.1", "--out", "{f}/rec.bin"],
        ["map", "--out", "{f}"],
        ["evaluate", "random", "--suite", "heldout", "--out", "{f}/ev"],
    ],
    ids=["explore", "world show", "s300 record", "map", "evaluate"],
)
def test_out_under_a_regular_file_is_refused(argv, a_file, capsys):
    code, err = _run([a.replace("{f}", str(a_file)) for a in argv], capsys)
    assert code == 2 and "--out" in err and f"{a_file} is a file" in err


def test_an_output_file_that_is_a_folder_is_refused(tmp_path, capsys):
    code, err = _run(["world", "show", "thesis-room", "--out", str(tmp_path)], capsys)
    assert code == 2 and f"{tmp_path} is a folder, not a file" in err


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (WORLD_OK.replace("x_m: 0.0", "x_m: 1e300"), ":3: start.x_m: 1e+300 is outside +-10000"),
        (
            WORLD_OK.replace("name: ok\n", "name: ok\nname: again\n"),
            ":3: yaml: name: duplicate key (first on line 2)",
        ),
        (
            WORLD_OK + "  - [[0, 3], [4, 0], [4, 3], [0, 0]]\n",
            ":6: walls[1]: meets itself: its edges 0 and 2",
        ),
        (
            WORLD_OK + "obstacles:\n  - [[3, 1], [4, 2], [4, 1], [3, 2]]\n",
            ":7: obstacles[0]: is not a simple polygon",
        ),
    ],
    ids=["1e300", "duplicate key", "self-crossing wall", "bow-tie obstacle"],
)
def test_bad_world_files_are_refused_with_their_line(text, message, tmp_path, capsys):
    path = tmp_path / "w.yaml"
    path.write_text(text)
    code, err = _run(["world", "check", str(path)], capsys)
    assert code == 2 and f"{path}{message}" in err


def test_scientific_notation_is_a_number_in_world_files(tmp_path):
    from reflex_gym.world.format import load_world_file

    path = tmp_path / "w.yaml"
    path.write_text(WORLD_OK.replace("x_m: 0.0", "x_m: 2.5e-1").replace("[9, 5]", "[9, 5E0]"))
    world = load_world_file(path)
    assert world.start_pose.x_m == 0.25 and world.walls[0][2, 1] == 5.0


def test_a_world_too_big_to_rasterise_is_refused_with_its_extent(tmp_path, capsys):
    path = tmp_path / "huge.yaml"
    path.write_text(WORLD_OK.replace("[[-1, -1], [9, -1], [9, 5], [-1, 5], [-1, -1]]",
                                     "[[-9000, -9000], [9000, -9000], [9000, 9000], [-9000, 9000], [-9000, -9000]]"))  # fmt: skip
    code, err = _run(["world", "check", str(path)], capsys)
    assert code == 2 and "spans 18000 m x 18000 m" in err and "67,108,864 cells" in err
    code, err = _run(["explore", "--world", str(path), "--fidelity", "fast"], capsys)
    assert code == 2 and "more than the 8192 cells per side" in err


def test_gdop_percentiles_of_a_world_without_reflectors_are_inf_not_nan(tmp_path, capsys):
    path = tmp_path / "w.yaml"
    path.write_text(WORLD_OK)
    code = main(["world", "check", str(path)])
    out = capsys.readouterr().out
    assert code == 1 and "fewest visible 0" in out  # the check fails: no reflectors
    assert "p95 inf" in out and "median inf" in out and "nan" not in out


def test_env_arguments_and_actions_are_checked_by_name():
    from reflex_gym.envs.explore import ExploreEnv

    for kwargs, message in [
        ({"map_size_cells": 2.5}, "map_size_cells must be an integer >= 16"),
        ({"stop_s": -1}, "stop_s must be 0 or more"),
        ({"map_resolution_m": math.nan}, "map_resolution_m must be finite"),
        ({"map_resolution_m": 0.0}, "map_resolution_m must be above 0"),
        ({"path_weight": "x"}, "path_weight must be a number"),
    ]:
        with pytest.raises(ValueError, match=message):
            ExploreEnv("thesis-room", fidelity="fast", **kwargs)
    env = ExploreEnv("thesis-room", fidelity="fast")
    env.reset(seed=0)
    for action, message in [
        (np.array([0.1 + 1j, 0.2]), "dtype complex128"),
        (np.array([True, False]), "dtype bool"),
        (np.zeros((2, 1)), r"shape \(2,\), got \(2, 1\)"),
        (np.array([np.nan, 0.0]), "finite"),
        (["a", "b"], "2 real numbers"),
    ]:
        with pytest.raises(ValueError, match=message):
            env.step(action)
    env.step(np.array([0.0, 0.0], np.float32))  # a good action still works


def test_library_checks_behind_the_options():
    from reflex_gym.apps.localization_experiment import resolution_experiment
    from reflex_gym.hardware.s300.driver import check_baudrate
    from reflex_gym.world.load import load_world

    with pytest.raises(ValueError, match="repetitions must be a whole number of at least 1"):
        resolution_experiment(load_world("thesis-localization"), repetitions=0)
    with pytest.raises(ValueError, match="baud rate must be a whole number of at least 1"):
        check_baudrate(0)


def _commands(parser, prefix=()):
    """(argv prefix, parser) of every command in the ``reflex`` tree."""
    import argparse

    subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    if not subs:
        yield prefix, parser
    for action in subs:
        for name, sub in action.choices.items():
            yield from _commands(sub, (*prefix, name))


def _numeric_options():
    from reflex_gym.apps import common
    from reflex_gym.apps.cli import _parser

    checked = {
        common.positive_int,
        common.non_negative_int,
        common.positive_float,
        common.non_negative_float,
        common.finite_float,
    }
    out = []
    for prefix, parser in _commands(_parser()):
        for action in parser._actions:
            if not action.option_strings:
                continue
            assert action.type not in (int, float), (
                f"reflex {' '.join(prefix)} {action.option_strings[0]} takes a bare "
                f"{action.type.__name__}: give it a checked type from reflex_gym.apps.common"
            )
            if action.type in checked:
                nargs = action.nargs if isinstance(action.nargs, int) else 1
                out.append((prefix, action.option_strings[0], nargs))
    return out


NUMERIC_OPTIONS = _numeric_options()


def test_the_walk_finds_the_numeric_options():
    names = {(" ".join(p), o) for p, o, _ in NUMERIC_OPTIONS}
    assert ("explore", "--size") in names and ("s300 view", "--baud") in names
    assert len(NUMERIC_OPTIONS) >= 30


@pytest.mark.parametrize("bad", ["nan", "abc", "-1e9", "inf"])
@pytest.mark.parametrize(
    ("prefix", "option", "nargs"),
    NUMERIC_OPTIONS,
    ids=[f"{' '.join(p)} {o}" for p, o, _ in NUMERIC_OPTIONS],
)
def test_every_numeric_option_of_every_command_refuses_nonsense(prefix, option, nargs, bad, capsys):
    if bad == "-1e9" and option == "--pose":
        pytest.skip("a pose may be anywhere")
    code, err = _run([*prefix, option, *([bad] * nargs)], capsys)
    assert code == 2 and f"argument {option}" in err
