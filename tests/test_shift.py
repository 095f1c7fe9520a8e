"""Scale + shift: the road recovers the network's inverse-depth shift, given the horizon."""

import math

import numpy as np
import pytest
from conftest import requires_shared

from roadscale import RoadCalibrator
from roadscale.calibration import Calibration, CalibrationKind
from roadscale.calibration.shift import fit_scale_and_shift
from roadscale.synth import plane_scene

H = 1.65


def network_like(depth: np.ndarray, scale: float, shift: float) -> np.ndarray:
    """The relative depth of a network whose inverse depth is off by ``shift`` (1/m) and ``scale``:
    1 / z = 1 / (scale d) + shift, so d = 1 / (scale (1 / z - shift)). The sky (0), and what the
    shift would put past the horizon, get the network's farthest depth."""
    with np.errstate(divide="ignore"):
        inverse = np.where(depth > 0, 1.0 / depth, 0.0) - shift
    return 1.0 / (scale * np.maximum(inverse, 1e-4))


@pytest.fixture(scope="module")
def level():
    return plane_scene(camera_height=H, seed=3)


@pytest.mark.parametrize("shift", [0.004, 0.012, -0.003])
def test_the_road_gives_back_the_scale_and_the_shift(level, shift):
    relative = network_like(level.depth, 20.0, shift)
    cal = RoadCalibrator(kind="scale+shift").calibrate(relative, level.road_mask, level.K)
    assert cal.ok and cal.kind == CalibrationKind.SCALE_SHIFT
    assert cal.shift == pytest.approx(shift, abs=2e-5)
    assert cal.scale == pytest.approx(20.0, rel=1e-3)
    # Every pixel with depth comes back in metres, the walls and cars off the road too.
    seen = (level.depth > 0) & (level.depth < 80)
    metric = cal.metric_depth(relative)
    assert np.nanmax(np.abs(metric[seen] / level.depth[seen] - 1)) < 2e-3
    # The scale-only calibration of the same frame is off far away: what the shift is for.
    plain = RoadCalibrator().calibrate(relative, level.road_mask, level.K)
    far = seen & (level.depth > 40)
    assert np.median(np.abs(plain.metric_depth(relative)[far] / level.depth[far] - 1)) > 0.05


def test_no_shift_stays_no_shift_and_scale_only_is_unchanged(level):
    relative = level.depth / 17.0
    shifted = RoadCalibrator(kind="scale+shift").calibrate(relative, level.road_mask, level.K)
    plain = RoadCalibrator().calibrate(relative, level.road_mask, level.K)
    assert abs(shifted.shift) < 1e-6 and shifted.scale == pytest.approx(plain.scale, rel=1e-6)
    assert plain.kind == CalibrationKind.SCALE and plain.shift == 0.0
    # A scale-only calibration's metres are exactly scale x depth, to the bit.
    assert np.array_equal(plain.metric_depth(relative), relative * plain.scale)


def test_the_horizon_decides_the_shift():
    """A pitch the calibrator does not know reads as a shift of -pitch / h (the sensitivity that the
    camera file's pitch is there for); told the pitch, the shift is the network's own."""
    pitch = 0.8
    scene = plane_scene(camera_height=H, pitch_deg=pitch, seed=5)
    relative = network_like(scene.depth, 12.0, 0.005)
    told = RoadCalibrator(kind="scale+shift", expected_pitch_deg=pitch).calibrate(
        relative, scene.road_mask, scene.K
    )
    assert told.shift == pytest.approx(0.005, abs=3e-5)
    level = RoadCalibrator(kind="scale+shift").calibrate(relative, scene.road_mask, scene.K)
    assert level.shift == pytest.approx(0.005 - math.radians(pitch) / H, abs=3e-4)


def test_a_tiny_wobble_of_the_depth_moves_the_fit_by_as_little(level):
    """No random draws in the shift fit: another backend's 1e-6 changes scale and shift by ~1e-6."""
    relative = network_like(level.depth, 9.0, 0.006)
    noisy = relative * np.random.default_rng(0).normal(1.0, 0.02, relative.shape)
    fit = RoadCalibrator(kind="scale+shift")
    base = fit.calibrate(noisy, level.road_mask, level.K)
    for seed in range(5):
        wobble = 1.0 + 1e-6 * np.random.default_rng(seed + 1).standard_normal(noisy.shape)
        other = fit.calibrate(noisy * wobble, level.road_mask, level.K)
        assert other.scale == pytest.approx(base.scale, rel=1e-4)
        assert other.shift == pytest.approx(base.shift, abs=1e-5 * abs(base.shift) + 1e-8)


def test_an_implausible_shift_keeps_the_scale_only_calibration(level):
    relative = network_like(level.depth, 9.0, 0.2)  # atan(1.65 x 0.2) = 18 deg of tilt
    cal = RoadCalibrator(kind="scale+shift").calibrate(relative, level.road_mask, level.K)
    if cal.ok:
        assert cal.kind == CalibrationKind.SCALE and cal.shift == 0.0


def test_metric_depth_beyond_the_horizon_is_no_depth():
    cal = Calibration(scale=2.0, ok=True, method="road", kind="scale+shift", shift=-0.01)
    depth = np.array([1.0, 10.0, 60.0])  # 2, 20 m scaled; 120 m is past 1 / 0.01 = 100 m
    metric = cal.metric_depth(depth)
    assert metric[0] == pytest.approx(1 / (1 / 2.0 - 0.01)) and np.isnan(metric[2])
    assert np.allclose(cal.metric_depth_of_inverse(1.0 / depth[:2]), metric[:2])
    assert {"calibration", "shift", "shift_std"} <= set(cal.as_row())


def test_the_fit_refuses_what_cannot_separate_shift_from_scale():
    # Every point at one distance: no spread to tell a shift from a scale.
    points = np.column_stack([np.linspace(-1, 1, 50), np.full(50, H), np.full(50, 10.0)])
    assert fit_scale_and_shift(points, np.array([0.0, 1.0, 0.0]), H, 1.0) is None
    # Points above the assumed horizon are no road.
    assert fit_scale_and_shift(-points, np.array([0.0, 1.0, 0.0]), H, 1.0) is None


def test_a_bad_kind_is_one_clear_error():
    with pytest.raises(ValueError, match="kind must be one of 'scale', 'scale\\+shift'"):
        RoadCalibrator(kind="shift")


@requires_shared
def test_on_real_kitti_frames_the_shift_beats_scale_only():
    """Drive 0060 frames 0, 10, 20, 30 with RT-MonoDepth-S and the ground detector: scale + shift has a
    lower Abs Rel than scale-only against the LiDAR (on all 49 shared frames: 0.174 against 0.204)."""
    from conftest import KITTI_RAW, MODELS

    from roadscale.calibration import RoadCalibrator as Road
    from roadscale.kitti import KittiFrames
    from roadscale.kitti.split import SplitEntry
    from roadscale.metrics import evaluate_metric, evaluation_mask, resize_prediction
    from roadscale.networks import load_depth_model
    from roadscale.road_sources import RoadFrame, road_source_from_spec

    entries = [SplitEntry("2011_09_26/2011_09_26_drive_0060_sync", i) for i in (0, 10, 20, 30)]
    frames = KittiFrames(entries, raw_root=KITTI_RAW)
    model = load_depth_model(MODELS / "rtmonodepth-s" / "mono_640x192")
    road = road_source_from_spec("ground")
    errors = {"scale": [], "scale+shift": []}
    for i in range(len(entries)):
        depth = model.predict_depth(frames.image(i))[0]
        K = frames.calibration(i).K_for(depth.shape)
        mask = road.road_mask(RoadFrame(depth=depth, K=K, frames=frames, index=i))
        gt = frames.ground_truth(i)[0]
        valid = evaluation_mask(gt, 1e-3, 80, "garg")
        pred = resize_prediction(depth, gt.shape)
        for kind in errors:
            cal = Road(kind=kind).calibrate(depth, mask, K)
            assert cal.ok
            errors[kind].append(evaluate_metric(gt, cal.metric_depth(pred), valid).abs_rel)
    assert np.mean(errors["scale+shift"]) < 0.95 * np.mean(errors["scale"])


@requires_shared
def test_a_wobble_of_the_depth_does_not_move_the_default_calibration_on_real_frames():
    """What another backend or batch gives (a 1e-6 relative change of the depth) flips pixels of
    the ground detector's mask; scale + shift moves under 0.05% on every frame for it (the
    scale-only plane's seeded subset moved up to 1.8% on these frames)."""
    from conftest import KITTI_RAW, MODELS

    from roadscale.kitti import KittiFrames
    from roadscale.kitti.split import SplitEntry
    from roadscale.networks import load_depth_model
    from roadscale.road_sources import RoadFrame, road_source_from_spec

    entries = [SplitEntry("2011_09_26/2011_09_26_drive_0060_sync", i) for i in range(0, 40, 3)]
    frames = KittiFrames(entries, raw_root=KITTI_RAW)
    model = load_depth_model(MODELS / "rtmonodepth-s" / "mono_640x192")
    road = road_source_from_spec("ground")
    fit = RoadCalibrator(kind="scale+shift")
    worst = 0.0
    for i in range(len(entries)):
        depth = model.predict_depth(frames.image(i))[0]
        K = frames.calibration(i).K_for(depth.shape)
        base = fit.calibrate(depth, road.road_mask(RoadFrame(depth=depth, K=K)), K)
        for seed in range(3):
            wobbled = depth * (1 + 1e-6 * np.random.default_rng(seed).standard_normal(depth.shape))
            other = fit.calibrate(wobbled, road.road_mask(RoadFrame(depth=wobbled, K=K)), K)
            worst = max(worst, abs(other.scale / base.scale - 1))
    assert worst < 5e-4


@requires_shared
def test_predict_takes_scale_and_shift_for_a_640_network_and_says_what_it_assumed(tmp_path):
    """The default (`--calibration auto`) on RT-MonoDepth-S: the tables carry the kind and the shift,
    the manifest records it per camera, and the log says once that the horizon was taken as level."""
    import csv
    import json

    from conftest import KITTI_RAW, MODELS
    from helpers import run_predict

    drive = KITTI_RAW / "2011_09_26" / "2011_09_26_drive_0060_sync" / "image_02" / "data"
    calib = KITTI_RAW / "2011_09_26" / "calib_cam_to_cam.txt"
    model = MODELS / "rtmonodepth-s" / "mono_640x192"
    frames = [drive / f"{i:010d}.png" for i in (0, 20)]
    out = tmp_path / "auto"
    proc = run_predict(*frames, "--calib", calib, "--depth-model", model, "--outputs", "depth", "-o", out)
    assert proc.returncode == 0, proc.stderr
    said = " ".join(proc.stdout.split())
    assert "calibration: scale+shift (auto, for a 640-pixel-wide network" in said
    assert said.count("takes the horizon from the camera's mounting, here taken as level") == 1
    rows = list(csv.DictReader(open(out / "calibration.csv")))
    assert [r["calibration"] for r in rows] == ["scale+shift"] * 2
    assert all(0 < float(r["shift"]) < 0.05 for r in rows)  # KITTI: a few thousandths of 1/m
    manifest = json.loads((out / "manifest.json").read_text())
    assert {c["calibration"] for c in manifest["cameras"].values()} == {"scale+shift"}
    # The depth file holds the shifted metres: 1 / z = 1 / (scale d) + shift on every pixel.
    depth = np.load(out / "depth" / "0000000000.npy")
    plain = tmp_path / "scale"
    proc = run_predict(frames[0], "--calib", calib, "--depth-model", model, "--outputs", "depth",
                       "--calibration", "scale", "--pitch", "0", "--roll", "0", "-o", plain)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    said = " ".join(proc.stdout.split())
    assert "calibration: scale (" in said and "here taken as level" not in said
    row = next(csv.DictReader(open(plain / "calibration.csv")))
    assert row["calibration"] == "scale" and float(row["shift"]) == 0.0
    relative = np.load(plain / "depth" / "0000000000.npy") / float(row["scale"])
    shifted = rows[0]
    expected = 1.0 / (1.0 / (float(shifted["scale"]) * relative) + float(shifted["shift"]))
    seen = np.isfinite(depth) & np.isfinite(expected)
    assert seen.mean() > 0.9 and np.allclose(depth[seen], expected[seen], rtol=1e-4)
