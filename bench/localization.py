"""Localization: the thesis's resolution experiment, random poses, robustness, tracking, latency."""

from __future__ import annotations

from reflex_gym.apps.localization_experiment import (
    latency,
    random_pose_experiment,
    resolution_experiment,
    tracking_experiment,
)
from reflex_gym.world.load import BUILTIN_WORLDS, load_world

CONDITIONS = (
    ("clean", {}),
    ("1-3 spurious clusters", {"spurious": (1, 3)}),
    ("half the reflectors occluded", {"occlude_fraction": 0.5}),
)


def run(quick: bool = False) -> dict:
    """All localization experiments; returns a dict of tables (lists of rows)."""
    reps = 30 if quick else 100
    trials = 200 if quick else 1000
    res = resolution_experiment(load_world("thesis-localization"), repetitions=reps, seed=0)
    resolution = []
    for m, label in (("thesis", "thesis method"), ("wls", "default (wls)")):
        st = res.stats[m]
        resolution.append(
            {
                "method": label,
                "fixes": st.count,
                "rmse_X_cm": 100 * st.rmse_y_m,
                "rmse_Y_cm": 100 * st.rmse_x_m,
                "rmse_theta_deg": st.rmse_heading_deg,
                "max_pos_cm": 100 * st.max_position_m,
                "not_ok": res.failures[m],
            }
        )
    random_rows, tracking_rows, latency_rows = [], [], []
    for name in BUILTIN_WORLDS:
        world = load_world(name)
        for cond, kwargs in CONDITIONS:
            r = random_pose_experiment(world, trials, seed=1, **kwargs)
            random_rows.append(
                {
                    "world": name,
                    "condition": cond,
                    "trials": r.trials,
                    "ok": r.status_counts["ok"],
                    "rmse_cm": 100 * r.stats_ok.rmse_position_m,
                    "p99_cm": 100 * r.stats_ok.p99_position_m,
                    "max_cm": 100 * r.stats_ok.max_position_m,
                    "rmse_theta_deg": r.stats_ok.rmse_heading_deg,
                    "ok_with_lt3_visible": r.ok_with_fewer_than_3_visible,
                    "err_gt10cm_with_ge3": r.error_over_10cm_with_3_visible,
                    "not_ok_with_ge3": r.not_ok_with_3_visible,
                    "ambiguous": r.status_counts["ambiguous"],
                }
            )
        t = tracking_experiment(world, seed=2)
        tracking_rows.append(
            {
                "world": name,
                "scans": t.scans,
                "path_m": t.path_length_m,
                "max_err_cm": 100 * t.stats.max_position_m,
                "rmse_cm": 100 * t.stats.rmse_position_m,
                "max_theta_deg": t.stats.max_heading_deg,
                "ok": t.status_counts["ok"],
                "degraded": t.status_counts["degraded"],
                "lost": t.status_counts["lost"],
                "map_start": t.reflectors_in_map_start,
                "map_end": t.reflectors_in_map_end,
                "world_reflectors": t.reflectors_in_world,
            }
        )
        lat = latency(world, scans=200 if quick else 500)
        latency_rows.append({"world": name, **lat})
    return {
        "resolution": resolution,
        "random": random_rows,
        "tracking": tracking_rows,
        "latency": latency_rows,
    }


def _table(rows: list[dict], cols: list[tuple[str, str, str]]) -> str:
    head = "| " + " | ".join(c[1] for c in cols) + " |"
    sep = "|" + "|".join("---" if i == 0 else "---:" for i in range(len(cols))) + "|"
    lines = [head, sep]
    for r in rows:
        lines.append(
            "| " + " | ".join(format(r[k], f) if f else str(r[k]) for k, _, f in cols) + " |"
        )
    return "\n".join(lines)


def format_table(result: dict) -> str:
    """Markdown tables of :func:`run`'s result."""
    out = [
        "### Resolution experiment (thesis Table 4.1/4.2; thesis frame; real S300: X 1.24 cm, Y 1.50 cm, theta 0.728 deg)",
        "",
    ]
    out.append(
        _table(
            result["resolution"],
            [
                ("method", "method", ""),
                ("fixes", "fixes", ""),
                ("rmse_X_cm", "RMSE X (cm)", ".2f"),
                ("rmse_Y_cm", "RMSE Y (cm)", ".2f"),
                ("rmse_theta_deg", "RMSE theta (deg)", ".3f"),
                ("max_pos_cm", "max position error (cm)", ".2f"),
                ("not_ok", "not ok", ""),
            ],
        )
    )
    out += ["", "### Global localization from random reachable poses (surveyed reflector map)", ""]
    out.append(
        _table(
            result["random"],
            [
                ("world", "world", ""),
                ("condition", "condition", ""),
                ("trials", "trials", ""),
                ("ok", "ok", ""),
                ("rmse_cm", "RMSE (cm)", ".2f"),
                ("p99_cm", "p99 (cm)", ".2f"),
                ("max_cm", "max (cm)", ".2f"),
                ("rmse_theta_deg", "RMSE theta (deg)", ".3f"),
                ("err_gt10cm_with_ge3", "ok & err > 10 cm", ""),
                ("ok_with_lt3_visible", "ok with < 3 visible", ""),
                ("not_ok_with_ge3", "not ok with >= 3 visible", ""),
                ("ambiguous", "ambiguous", ""),
            ],
        )
    )
    out += [
        "",
        "### Tracking a drive (0.3 m/s, 0.6 rad/s turns, a scan every 40 ms, noisy odometry; map from the first scan, growing)",
        "",
    ]
    out.append(
        _table(
            result["tracking"],
            [
                ("world", "world", ""),
                ("scans", "scans", ""),
                ("path_m", "path (m)", ".1f"),
                ("max_err_cm", "max error (cm)", ".2f"),
                ("rmse_cm", "RMSE (cm)", ".2f"),
                ("max_theta_deg", "max theta error (deg)", ".3f"),
                ("ok", "ok", ""),
                ("degraded", "degraded", ""),
                ("lost", "lost", ""),
                ("map_start", "map at start", ""),
                ("map_end", "map at end", ""),
                ("world_reflectors", "reflectors in world", ""),
            ],
        )
    )
    out += [
        "",
        "### Latency per scan (update() while tracking: extraction + gating + fit + map growth)",
        "",
    ]
    out.append(
        _table(
            result["latency"],
            [
                ("world", "world", ""),
                ("scans", "scans", ""),
                ("track_p50_ms", "p50 (ms)", ".3f"),
                ("track_p95_ms", "p95 (ms)", ".3f"),
                ("track_max_ms", "max (ms)", ".3f"),
                ("global_p50_ms", "global p50 (ms)", ".2f"),
                ("global_p95_ms", "global p95 (ms)", ".2f"),
            ],
        )
    )
    return "\n".join(out)
