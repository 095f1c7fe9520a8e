import numpy as np
import pytest
from conftest import MODELS, requires_shared
from hypothesis import given, settings
from hypothesis import strategies as st

from roadscale import (
    CalibrationFailed,
    FixedRoadPlane,
    Frame,
    GTMedianScale,
    GTSingleScale,
    RawScale,
    Reason,
    RoadCalibrator,
)
from roadscale.synth import plane_scene


@pytest.fixture(scope="module")
def tilted():
    return plane_scene(pitch_deg=1.5, roll_deg=-0.8, camera_height=1.65, seed=1)


def test_flat_road_scaled_by_one_over_k_gives_scale_k():
    scene = plane_scene(camera_height=1.65)
    for k in (0.03, 1.0, 31.7):
        cal = RoadCalibrator(camera_height=1.65).calibrate(scene.depth / k, scene.road_mask, scene.K)
        assert cal.ok and cal.reason == ""
        assert cal.scale == pytest.approx(k, rel=1e-9)


def test_known_pitch_and_roll_are_recovered(tilted):
    cal = RoadCalibrator().calibrate(tilted.depth / 20.0, tilted.road_mask, tilted.K)
    assert cal.ok
    assert cal.pitch_deg == pytest.approx(1.5, abs=1e-6)
    assert cal.roll_deg == pytest.approx(-0.8, abs=1e-6)
    assert cal.scale == pytest.approx(20.0, rel=1e-6)
    np.testing.assert_allclose(cal.metric_plane.normal, tilted.normal, atol=1e-8)
    assert cal.metric_plane.offset == pytest.approx(1.65)


@settings(max_examples=25, deadline=None)
@given(k=st.floats(1e-3, 1e3))
def test_metric_depth_does_not_depend_on_the_input_scale(k):
    scene = plane_scene(pitch_deg=0.7, roll_deg=0.4, seed=2)
    noise = np.random.default_rng(0).normal(1.0, 0.01, scene.depth.shape)
    rel = scene.depth * noise / 17.0
    calibrator = RoadCalibrator()
    a = calibrator.calibrate(rel, scene.road_mask, scene.K)
    b = calibrator.calibrate(rel * k, scene.road_mask, scene.K)
    np.testing.assert_allclose(b.metric_depth(rel * k), a.metric_depth(rel), rtol=1e-6)


def test_obstacles_inside_the_mask_do_not_move_the_scale(tilted):
    rng = np.random.default_rng(4)
    depth = tilted.depth.copy()
    mask = tilted.road_mask.copy()
    # A bad segmentation: 30% of the road pixels get the depth of something 1 m higher.
    road = np.flatnonzero(mask)
    bad = rng.choice(road, int(0.3 * road.size), replace=False)
    depth.flat[bad] *= 0.6
    cal = RoadCalibrator().calibrate(depth / 5.0, mask, tilted.K)
    assert cal.ok and cal.scale == pytest.approx(5.0, rel=0.005)
    assert 0.6 < cal.inlier_ratio < 0.8


def test_no_road_pixels_is_a_result_not_a_crash(tilted):
    cal = RoadCalibrator().calibrate(tilted.depth, np.zeros_like(tilted.road_mask), tilted.K)
    assert not cal.ok and cal.reason == Reason.TOO_FEW_POINTS and np.isnan(cal.scale)
    with pytest.raises(CalibrationFailed, match="too_few_points"):
        cal.metric_depth(tilted.depth)


def test_too_few_points_names_the_count(tilted):
    calibrator = RoadCalibrator(min_points=100)
    usable = calibrator.road_pixels(tilted.depth, tilted.road_mask, tilted.K)
    mask = np.zeros_like(tilted.road_mask)
    rows, cols = np.nonzero(usable)
    mask[rows[-50:], cols[-50:]] = True
    cal = calibrator.calibrate(tilted.depth, mask, tilted.K)
    assert cal.reason == Reason.TOO_FEW_POINTS and cal.num_points == 50


def test_a_wall_labelled_road_is_rejected_as_too_steep(tilted):
    # Every pixel at the depth of a plane 40 degrees off the road normal.
    from roadscale.geometry import normal_from_pitch_roll, pixel_rays

    n = normal_from_pitch_roll(40.0, 0.0)
    rays = pixel_rays(tilted.K, tilted.depth.shape)
    with np.errstate(divide="ignore"):
        depth = np.where(rays @ n > 0, 2.0 / (rays @ n), 0.0)
    cal = RoadCalibrator().calibrate(depth, depth > 0, tilted.K)
    assert not cal.ok and cal.reason == Reason.PLANE_TOO_STEEP
    assert cal.pitch_deg == pytest.approx(40.0, abs=0.01)


def test_a_scale_far_from_the_level_road_scale_is_refused():
    pitched = plane_scene(pitch_deg=3.0)  # the level-road scale is off by ~20% here
    loose = RoadCalibrator().calibrate(pitched.depth / 7.0, pitched.road_mask, pitched.K)
    assert loose.ok and loose.scale == pytest.approx(7.0, rel=1e-6)
    strict = RoadCalibrator(max_flat_ratio=1.05).calibrate(pitched.depth / 7.0, pitched.road_mask, pitched.K)
    assert not strict.ok and strict.reason == Reason.DISAGREES_WITH_FLAT_ROAD


def test_collinear_road_points_are_a_degenerate_fit(tilted):
    mask = np.zeros_like(tilted.road_mask)
    col = int(tilted.K[0, 2])
    mask[:, col] = tilted.road_mask[:, col]  # one image column: points on a line
    cal = RoadCalibrator(min_points=10).calibrate(tilted.depth, mask, tilted.K)
    assert not cal.ok and cal.reason == Reason.DEGENERATE_FIT


def test_a_cloud_of_points_is_not_a_road(tilted):
    rng = np.random.default_rng(0)
    depth = tilted.depth * rng.uniform(0.3, 3.0, tilted.depth.shape)
    cal = RoadCalibrator(max_tilt_deg=90.0).calibrate(depth, tilted.road_mask, tilted.K)
    assert not cal.ok and cal.reason == Reason.ROAD_NOT_PLANAR


def test_few_inliers_are_rejected(tilted):
    rng = np.random.default_rng(0)
    depth = tilted.depth.copy()
    road = np.flatnonzero(tilted.road_mask)
    bad = rng.choice(road, int(0.45 * road.size), replace=False)
    depth.flat[bad] *= rng.uniform(0.3, 0.8, bad.size)
    ok = RoadCalibrator().calibrate(depth, tilted.road_mask, tilted.K)
    assert ok.ok and 0.5 < ok.inlier_ratio < 0.6
    strict = RoadCalibrator(min_inlier_ratio=0.7).calibrate(depth, tilted.road_mask, tilted.K)
    assert not strict.ok and strict.reason == Reason.TOO_FEW_INLIERS


def test_bad_arguments_raise_clear_errors(tilted):
    cal = RoadCalibrator()
    with pytest.raises(ValueError, match="does not match depth shape"):
        cal.calibrate(tilted.depth, tilted.road_mask[:-1], tilted.K)
    K = tilted.K.copy()
    K[0, 0] = np.inf
    with pytest.raises(ValueError, match="non-finite"):
        cal.calibrate(tilted.depth, tilted.road_mask, K)
    with pytest.raises(ValueError, match="camera_height"):
        RoadCalibrator(camera_height=0.0)
    with pytest.raises(ValueError, match="camera_height"):
        RoadCalibrator(camera_height=-1.65)
    with pytest.raises(ValueError, match="empty"):
        cal.calibrate(np.zeros((0, 0)), np.zeros((0, 0), dtype=bool), tilted.K)
    with pytest.raises(ValueError, match="boolean"):
        cal.calibrate(tilted.depth, tilted.road_mask.astype(float), tilted.K)


def test_same_seed_same_scale_on_hard_frames():
    scene = plane_scene(seed=3)
    rng = np.random.default_rng(1)
    depth = scene.depth * rng.normal(1, 0.05, scene.depth.shape)
    mask = scene.road_mask & (rng.random(scene.depth.shape) < 0.02)
    a = RoadCalibrator(seed=5).calibrate(depth, mask, scene.K)
    b = RoadCalibrator(seed=5).calibrate(depth, mask, scene.K)
    assert a.scale == b.scale


# ---- baselines, one interface -------------------------------------------------------


def _frame(scene, k, gt_size=None):
    gt = scene.depth
    if gt_size is not None:
        gt = plane_scene(shape=gt_size, pitch_deg=scene.pitch_deg, roll_deg=scene.roll_deg).depth
    return Frame(depth=scene.depth / k, K=scene.K, road_mask=scene.road_mask, gt_depth=gt)


def test_every_method_has_the_same_interface(tilted):
    frame = _frame(tilted, 10.0)
    single = GTSingleScale().fit([frame])
    methods = [RawScale(), GTMedianScale(), single, FixedRoadPlane(), RoadCalibrator()]
    results = [m.estimate(frame) for m in methods]
    assert [r.method for r in results] == ["raw", "gt_median", "gt_single", "fixed_plane", "road"]
    assert all(r.ok for r in results)
    assert results[0].scale == 1.0
    assert results[1].scale == pytest.approx(10.0, rel=1e-9)
    assert results[2].scale == pytest.approx(10.0, rel=1e-9)
    assert results[4].scale == pytest.approx(10.0, rel=1e-9)


def test_fixed_plane_is_exact_on_a_level_road_and_biased_on_a_pitched_one():
    level = plane_scene(pitch_deg=0.0)
    pitched = plane_scene(pitch_deg=1.5)
    assert FixedRoadPlane().estimate(_frame(level, 4.0)).scale == pytest.approx(4.0, rel=1e-9)
    biased = FixedRoadPlane().estimate(_frame(pitched, 4.0)).scale
    assert abs(biased / 4.0 - 1) > 0.05  # a 1.5 degree pitch is already a large error
    assert RoadCalibrator().estimate(_frame(pitched, 4.0)).scale == pytest.approx(4.0, rel=1e-9)


def test_gt_median_works_across_resolutions():
    scene = plane_scene(shape=(192, 640))
    frame = _frame(scene, 25.0, gt_size=(375, 1242))
    assert GTMedianScale().estimate(frame).scale == pytest.approx(25.0, rel=0.01)


def test_single_scale_is_the_median_of_per_frame_ratios(tilted):
    frames = [_frame(tilted, k) for k in (10.0, 20.0, 40.0)]
    single = GTSingleScale().fit(frames)
    assert single.scale_ == pytest.approx(20.0)
    np.testing.assert_allclose(sorted(single.ratios_), [10.0, 20.0, 40.0])
    assert GTSingleScale().estimate(frames[0]).reason == Reason.NOT_FITTED
    assert GTSingleScale(scale=30.5).estimate(frames[0]).scale == 30.5
    with pytest.raises(ValueError, match="no frame"):
        GTSingleScale().fit([Frame(depth=tilted.depth)])


def test_methods_without_their_inputs_say_so(tilted):
    frame = Frame(depth=tilted.depth)
    assert GTMedianScale().estimate(frame).reason == Reason.NO_GROUND_TRUTH
    assert RoadCalibrator().estimate(frame).reason == Reason.NO_ROAD_MASK
    assert FixedRoadPlane().estimate(frame).reason == Reason.NO_ROAD_MASK


def test_the_interval_floor_is_the_depth_network_s_own(tmp_path):
    from roadscale.calibration.floors import DEFAULT_FLOOR, DEFAULT_JITTER, interval_floor_for
    from roadscale.pretrained import shipped_model_folder

    shipped = interval_floor_for(shipped_model_folder())
    assert (shipped.floor, shipped.jitter) == (DEFAULT_FLOOR, DEFAULT_JITTER) and "shipped" in shipped.network
    (tmp_path / "encoder.pth").write_bytes(b"another network")
    (tmp_path / "depth.pth").write_bytes(b"another network")
    for unknown in (tmp_path, None, tmp_path / "missing"):
        measured = interval_floor_for(unknown)
        assert measured.floor == DEFAULT_FLOOR and measured.network == ""


@requires_shared
def test_the_real_kitti_network_has_the_floor_measured_on_real_frames():
    from roadscale.calibration.floors import interval_floor_for

    real = interval_floor_for(MODELS / "rtmonodepth-s" / "mono_640x192")
    assert real.floor == 0.086 and real.jitter == 0.086 and "interval_calibration" in real.measured_on
    # Scale + shift has a floor of its own (scripts/interval_floor_frames.py); a given floor wins.
    from roadscale.calibration.floors import resolve_interval
    from roadscale.calibration.result import CalibrationKind

    folder = MODELS / "rtmonodepth-s" / "mono_640x192"
    assert real.shift_floor == 0.092
    assert resolve_interval(folder, None, CalibrationKind.SCALE_SHIFT)[:2] == (0.092, 0.086)
    assert resolve_interval(folder, None, CalibrationKind.SCALE)[:2] == (0.086, 0.086)
    assert resolve_interval(folder, 0.2, CalibrationKind.SCALE_SHIFT)[:2] == (0.2, 0.2)
