import math

from reflex_gym.train.episode_metrics import EpisodeMetrics


def test_episode_measures_per_env():
    m = EpisodeMetrics()
    steps = [
        (0, {"coverage": 0.5, "total_path_m": 3.0}, False),
        (1, {"coverage": 0.9, "total_path_m": 1.0}, False),
        (0, {"coverage": 0.96, "total_path_m": 7.0}, False),
        (1, {"coverage": 0.92, "total_path_m": 2.5}, True),  # env 1 ends short of 95 %
        (0, {"coverage": 0.99, "total_path_m": 9.5}, True),
    ]
    ended = [m.update(i, info, done) for i, info, done in steps]
    assert ended[:3] == [None, None, None]
    assert ended[3] == {"final_coverage": 0.92, "path_m": 2.5, "reached": 0.0, "steps": 2.0}
    assert ended[4] == {
        "final_coverage": 0.99, "path_m": 9.5, "reached": 1.0, "steps": 3.0, "T95_m": 7.0
    }  # fmt: skip
    # the next episode of env 0 starts afresh
    assert m.update(0, {"coverage": 0.97, "total_path_m": 0.5}, True)["T95_m"] == 0.5
    assert math.isnan(m.update(2, {}, True)["final_coverage"])
