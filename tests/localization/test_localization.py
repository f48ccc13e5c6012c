import math

import numpy as np
import pytest

from reflex_gym.apps.localization_experiment import add_spurious_clusters
from reflex_gym.geometry import Pose2D
from reflex_gym.localization import (
    ExtractionConfig,
    LocalizationStatus,
    LocalizerConfig,
    ReflectorLocalizer,
    ReflectorMap,
    ReflectorMapError,
    SolverError,
    extract_reflectors,
    fit_pose_wls,
    match_constellation,
    thesis_trilateration,
)
from reflex_gym.scan import S300_ANGLES_RAD, Scan
from reflex_gym.sim.s300 import S300NoiseModel, SimulatedS300
from reflex_gym.world.load import load_world
from reflex_gym.world.model import Reflector, World

from ..helpers import square_room

OK = LocalizationStatus.OK


def hall(reflectors, half=(6.0, 4.0)):
    hx, hy = half
    ring = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy], [-hx, -hy]])
    return World("hall", "", (ring,), reflectors=tuple(Reflector(x, y) for x, y in reflectors))


ASYM = [(-5.5, -3.2), (-1.3, -3.9), (4.1, -3.7), (5.8, 0.9), (2.2, 3.85), (-3.4, 3.7), (-5.9, 1.1)]


def test_extraction_finds_the_reflector_centre():
    world = square_room(half_m=5.0, reflectors=(Reflector(3.0, 1.0),))
    scan = SimulatedS300(world, noise=S300NoiseModel.noiseless()).scan_at(Pose2D(0, 0, 0))
    obs = extract_reflectors(scan).observations
    assert len(obs) == 1
    o = obs[0]
    assert o.range_m == pytest.approx(math.hypot(3, 1), abs=0.01)
    assert o.bearing_rad == pytest.approx(math.atan2(1, 3), abs=math.radians(0.25))
    assert o.first_beam <= 270 + round(math.degrees(math.atan2(1, 3)) * 2) <= o.last_beam
    # the thesis reading measures the front surface: about one radius short
    t = extract_reflectors(scan, ExtractionConfig(method="thesis")).observations[0]
    assert t.range_m == pytest.approx(math.hypot(3, 1) - 0.04, abs=0.01)


def test_extraction_rejects_groups_that_cannot_be_a_reflector():
    ranges = np.full(541, 2.0)
    flags = np.zeros(541, bool)
    flags[100:140] = True  # 40 beams (20 degrees) at 2 m: a shiny panel
    flags[300:304] = True  # 4 beams at 2 m: an 8 cm reflector there covers 4 or 5
    ranges[400:403] = 0.5
    flags[400] = True  # one beam at 0.5 m: a reflector would cover 18 beams: a glint
    res = extract_reflectors(Scan(ranges, flags))
    reasons = {a: why for a, _, why in res.rejected}
    assert "too wide" in reasons[100] and "too narrow" in reasons[400]
    assert [o.first_beam for o in res.observations] == [300]


def test_all_beams_flagged_and_no_reflectors():
    everything = Scan(np.full(541, 3.0), np.ones(541, bool))
    assert len(extract_reflectors(everything).observations) == 0
    loc = ReflectorLocalizer(ReflectorMap.from_world(hall(ASYM)))
    r = loc.update(everything)
    assert r.status is LocalizationStatus.LOST and "0 reflector" in r.message
    r = loc.update(Scan(np.full(541, 3.0), np.zeros(541, bool)))
    assert r.status is LocalizationStatus.LOST and r.pose is None


def test_thesis_trilateration_is_exact_on_exact_data():
    m = np.array([[4.0, 1.0], [-2.0, 3.0], [1.0, -3.5]])
    truth = Pose2D(0.4, -0.3, 0.7)
    d = np.hypot(m[:, 0] - truth.x_m, m[:, 1] - truth.y_m)
    b = np.arctan2(m[:, 1] - truth.y_m, m[:, 0] - truth.x_m) - truth.heading_rad
    p = thesis_trilateration(m, d, b)
    assert (p.x_m, p.y_m, p.heading_rad) == pytest.approx((0.4, -0.3, 0.7), abs=1e-9)
    with pytest.raises(SolverError, match="collinear"):
        thesis_trilateration(np.array([[0, 1.0], [0, 2.0], [0, 3.0]]), d, b)


def test_wls_fit_is_exact_and_its_covariance_is_calibrated():
    m = np.array([[4.0, 1.0], [-2.0, 3.0], [1.0, -3.5], [3.0, 3.0], [-3.0, -2.0]])
    truth = Pose2D(0.4, -0.3, 0.7)
    d = np.hypot(m[:, 0] - truth.x_m, m[:, 1] - truth.y_m)
    b = np.arctan2(m[:, 1] - truth.y_m, m[:, 0] - truth.x_m) - truth.heading_rad
    sr, sb = np.full(5, 0.01), np.full(5, 0.002)
    fit = fit_pose_wls(m, d, b, sr, sb, Pose2D(0, 0, 0))
    assert (fit.pose.x_m, fit.pose.y_m, fit.pose.heading_rad) == pytest.approx(
        (0.4, -0.3, 0.7), abs=1e-9
    )
    rng = np.random.default_rng(0)
    errs = []
    for _ in range(400):
        f = fit_pose_wls(
            m, d + rng.normal(0, 0.01, 5), b + rng.normal(0, 0.002, 5), sr, sb, Pose2D(0, 0, 0)
        )
        errs.append([f.pose.x_m - 0.4, f.pose.y_m + 0.3, f.pose.heading_rad - 0.7])
    emp = np.cov(np.array(errs).T)
    np.testing.assert_allclose(np.sqrt(np.diag(emp)), np.sqrt(np.diag(fit.covariance)), rtol=0.15)


def test_matching_survives_missing_and_spurious_reflectors():
    mp = np.array(ASYM)
    truth = Pose2D(0.7, -0.4, 2.1)
    seen = truth.inverse().transform_points(mp[[0, 2, 3, 5]])  # three missing
    spurious = np.array([[1.0, 1.0], [-2.0, 0.5]])
    hyps = match_constellation(np.vstack([seen, spurious]), mp)
    best = hyps[0]
    assert len(best.pairs) == 4
    assert sorted(j for _, j in best.pairs) == [0, 2, 3, 5]
    assert (best.pose.x_m, best.pose.y_m) == pytest.approx((0.7, -0.4), abs=1e-6)


def test_symmetric_layout_is_reported_ambiguous():
    # four reflectors at the corners of a rectangle: a half turn maps the layout onto itself
    world = hall([(-5.5, -3.5), (5.5, -3.5), (5.5, 3.5), (-5.5, 3.5)])
    for pose in (Pose2D(0.5, 0.2, 0.3), Pose2D(-1.0, 1.0, 2.0), Pose2D(2.0, -1.0, -1.0)):
        scan = SimulatedS300(world, noise=S300NoiseModel.noiseless()).scan_at(pose)
        r = ReflectorLocalizer(ReflectorMap.from_world(world)).update(scan)
        assert r.status is LocalizationStatus.AMBIGUOUS and r.pose is None
        assert "ambiguous" in r.message and len(r.alternatives) == 2
        # the truth and its half-turn image are the two candidates
        assert any(math.hypot(a.x_m - pose.x_m, a.y_m - pose.y_m) < 0.01 for a in r.alternatives)
        assert any(math.hypot(a.x_m + pose.x_m, a.y_m + pose.y_m) < 0.01 for a in r.alternatives)
    # the same room with an asymmetric fifth reflector is not ambiguous
    world5 = hall([(-5.5, -3.5), (5.5, -3.5), (5.5, 3.5), (-5.5, 3.5), (1.3, -3.9)])
    scan = SimulatedS300(world5, noise=S300NoiseModel.noiseless()).scan_at(Pose2D(0.5, 0.2, -1.0))
    assert ReflectorLocalizer(ReflectorMap.from_world(world5)).update(scan).ok


def test_global_localization_in_every_builtin_world():
    rng = np.random.default_rng(3)
    for name in ("thesis-corridor", "thesis-room", "thesis-obstacles", "thesis-localization"):
        world = load_world(name)
        sensor = SimulatedS300(world, seed=1)
        for rp in world.reference_poses:
            pose = Pose2D(rp.pose.x_m, rp.pose.y_m, float(rng.uniform(-math.pi, math.pi)))
            loc = ReflectorLocalizer(ReflectorMap.from_world(world))
            r = loc.update(sensor.scan_at(pose))
            visible = len(sensor.visible_reflectors(pose))
            if r.ok:
                assert visible >= 3
                assert math.hypot(r.pose.x_m - pose.x_m, r.pose.y_m - pose.y_m) < 0.03, (
                    name,
                    rp.label,
                )
                assert abs(
                    math.remainder(r.pose.heading_rad - pose.heading_rad, 2 * math.pi)
                ) < math.radians(0.5)
            else:
                assert r.pose is None or r.status is LocalizationStatus.DEGRADED


def test_first_scan_defines_the_map_frame():
    world = load_world("thesis-room")
    sensor = SimulatedS300(world, seed=0)
    loc = ReflectorLocalizer()
    r = loc.update(sensor.scan_at(world.start_pose))
    assert r.ok and r.pose == Pose2D(0.0, 0.0, 0.0)
    visible = sensor.visible_reflectors(world.start_pose)
    assert len(loc.map) == len(visible)
    truth = world.reflector_circles[visible, :2]
    for p in loc.map.positions_m:
        assert np.min(np.linalg.norm(truth - p, axis=1)) < 0.03


def test_tracking_with_motion_never_jumps_on_a_bad_scan():
    world = load_world("thesis-obstacles")
    sensor = SimulatedS300(world, seed=2)
    loc = ReflectorLocalizer(ReflectorMap.from_world(world))
    pose = Pose2D(0.0, 0.0, 0.0)
    assert loc.update(sensor.scan_at(pose)).ok
    step = Pose2D(0.012, 0.0, 0.0)  # 0.3 m/s for 40 ms
    rng = np.random.default_rng(0)
    for k in range(100):
        pose = pose.compose(step)
        scan = sensor.scan_at(pose)
        if k == 50:  # a bad scan: three spurious reflector-like clusters
            scan = add_spurious_clusters(scan, rng, 3)
        r = loc.update(scan, step)
        assert r.pose is not None
        assert math.hypot(r.pose.x_m - pose.x_m, r.pose.y_m - pose.y_m) < 0.02


def test_pose_stays_available_degraded_while_fewer_than_three_are_seen():
    world = load_world("thesis-room")
    sensor = SimulatedS300(world, seed=0)
    loc = ReflectorLocalizer(ReflectorMap.from_world(world))
    first = loc.update(sensor.scan_at(world.start_pose))
    assert first.ok
    blind = Scan(np.full(541, 3.0), np.zeros(541, bool))
    r = None
    for _ in range(5):
        r = loc.update(blind, Pose2D(0.01, 0.0, 0.0))
    assert r.status is LocalizationStatus.DEGRADED and r.pose is not None
    expected = first.pose.compose(Pose2D(0.05, 0.0, 0.0))
    assert (r.pose.x_m, r.pose.y_m) == pytest.approx((expected.x_m, expected.y_m), abs=1e-9)
    assert r.position_sigma_m() > 0.0
    for _ in range(700):  # with no fixes the uncertainty grows (2 cm per scan) until given up
        r = loc.update(blind, None)
    assert r.status is LocalizationStatus.LOST and r.pose is None


def test_map_grows_along_the_corridor():
    from reflex_gym.apps.localization_experiment import tracking_experiment

    report = tracking_experiment(load_world("thesis-corridor"), seed=0)
    assert report.reflectors_in_map_start < report.reflectors_in_world
    assert report.reflectors_in_map_end == report.reflectors_in_world
    assert report.stats.max_position_m < 0.05
    assert report.status_counts["lost"] == 0


def test_bad_reflector_map_and_motion_are_refused():
    with pytest.raises(ReflectorMapError, match="apart"):
        ReflectorMap(np.array([[1.0, 1.0], [1.02, 1.0], [3.0, 0.0]]))
    with pytest.raises(ReflectorMapError, match="finite"):
        ReflectorMap(np.array([[np.nan, 1.0]]))
    loc = ReflectorLocalizer(ReflectorMap.from_world(hall(ASYM)))
    with pytest.raises(ValueError, match="motion must be finite"):
        loc.update(Scan(np.full(541, 3.0), np.zeros(541, bool)), Pose2D(math.nan, 0, 0))


def test_thesis_method_uses_three_reflectors():
    world = load_world("thesis-localization")
    sensor = SimulatedS300(world, seed=0)
    loc = ReflectorLocalizer(config=LocalizerConfig(method="thesis"))
    assert loc.update(sensor.scan_at(world.start_pose)).ok
    target = world.reference_poses[0].pose
    r = loc.localize_global(sensor.scan_at(target))
    assert r.ok and r.num_matched == 3
    assert math.hypot(r.pose.x_m - target.x_m, r.pose.y_m - target.y_m) < 0.10


def test_observation_table_is_a_sequence():
    world = square_room(half_m=5.0, reflectors=(Reflector(3.0, 1.0), Reflector(-1.0, 3.0)))
    scan = SimulatedS300(world, noise=S300NoiseModel.noiseless()).scan_at(Pose2D(0, 0, 0))
    obs = extract_reflectors(scan).observations
    assert len(obs) == 2 and len(list(obs)) == 2
    assert obs[1].range_m == obs.range_m[1]
    np.testing.assert_allclose(obs.xy[0], obs[0].xy)
    assert (
        S300_ANGLES_RAD[obs[0].first_beam]
        <= obs[0].bearing_rad
        <= S300_ANGLES_RAD[obs[0].last_beam]
    )


def test_reflector_map_save_load_round_trip(tmp_path):
    world = load_world("thesis-corridor")
    sensor = SimulatedS300(world, seed=0)
    loc = ReflectorLocalizer()
    loc.update(sensor.scan_at(world.start_pose))
    path = loc.map.save(tmp_path / "reflectors.json")
    back = ReflectorMap.load(path)
    np.testing.assert_allclose(back.positions_m, loc.map.positions_m)
    np.testing.assert_allclose(back.weights, loc.map.weights, rtol=1e-12)
    # a localizer on the loaded map localizes the next scan globally
    r = ReflectorLocalizer(back).update(sensor.scan_at(world.start_pose))
    assert r.ok and math.hypot(r.pose.x_m, r.pose.y_m) < 0.02
    bad = tmp_path / "bad.json"
    bad.write_text('{"reflex_reflector_map": 1, "reflectors": [{"x_m": 1.0}]}')
    with pytest.raises(ReflectorMapError, match=r"bad.json: reflectors\[0\]"):
        ReflectorMap.load(bad)
    bad.write_text('{"reflex_reflector_map": 1,\n "reflectors": [')
    with pytest.raises(ReflectorMapError, match=r"bad.json:2: invalid JSON"):
        ReflectorMap.load(bad)


def test_three_equally_spaced_reflectors_on_one_wall_are_not_guessed():
    # regression: the orientation of a near-collinear triangle is noise; the reversed match
    # (the pose turned half round, outside the room) used to be accepted as ok
    layout = [(-2.0, 3.9), (0.0, 3.9), (2.0, 3.9), (-5.9, -1.0), (5.9, 0.7), (1.1, -3.9)]
    world = hall(layout)
    only_wall = hall(layout[:3])  # the other three occluded
    rmap = ReflectorMap.from_world(world)
    for seed in range(20):
        pose = Pose2D(0.3, 0.4, math.pi / 2 + 0.2)
        scan = SimulatedS300(only_wall, seed=seed).scan_at(pose)
        r = ReflectorLocalizer(rmap).update(scan)
        if r.ok:
            assert math.hypot(r.pose.x_m - pose.x_m, r.pose.y_m - pose.y_m) < 0.05
        else:
            assert r.status is LocalizationStatus.AMBIGUOUS and r.pose is None
