"""Sequence-level scale: the tracker and the smoother on sequences with a known scale."""

import math

import numpy as np
import pytest

from roadscale.temporal import FILLED, GATED, MEASURED, ScaleTracker, smooth_scales


def _drive(n=200, seed=0, noise=0.05, hidden=(), outliers=()):
    rng = np.random.default_rng(seed)
    truth = 20.0 * np.exp(np.cumsum(rng.normal(0, 0.01, n)))
    measured = truth * np.exp(rng.normal(0, noise, n))
    half = 1.645 * noise
    lows, highs = measured * math.exp(-half), measured * math.exp(half)
    for i in hidden:
        measured[i] = lows[i] = highs[i] = np.nan
    for i in outliers:
        measured[i] *= 1.8  # a wall taken for the road
    return truth, measured, lows, highs


def _error(a, b):
    return float(np.median(np.abs(np.asarray(a) / b - 1)))


def test_fusion_beats_single_frames_and_fills_hidden_frames():
    hidden = list(range(60, 75))  # a truck hides the road for 15 frames
    truth, measured, lows, highs = _drive(hidden=hidden, outliers=[20, 120, 121])
    per_frame = _error(measured[~np.isnan(measured)], truth[~np.isnan(measured)])
    tracker = ScaleTracker(drift=0.01, floor=0.01)
    online = [tracker.update(s, lo, hi) for s, lo, hi in zip(measured, lows, highs, strict=True)]
    offline = smooth_scales(measured, lows, highs, drift=0.01, floor=0.01)
    for fused in (online, offline):
        scales = np.array([f.scale for f in fused])
        assert np.all(np.isfinite(scales))  # every frame has a scale, the hidden ones too
        assert [fused[i].flag for i in hidden] == [FILLED] * len(hidden)
        assert {fused[i].flag for i in (20, 120, 121)} == {GATED}
        assert _error(scales, truth) < 0.6 * per_frame
    assert _error([f.scale for f in offline], truth) <= _error([f.scale for f in online], truth)
    # The filled frames' intervals widen with the gap, and still hold the truth.
    widths = [offline[i].scale_high / offline[i].scale_low for i in hidden]
    assert widths[7] > widths[0]
    covered = [f.scale_low <= t <= f.scale_high for f, t in zip(offline, truth, strict=True)]
    assert 0.8 < np.mean(covered) <= 1.0


def test_a_lasting_jump_restarts_the_filter():
    truth = np.r_[np.full(30, 20.0), np.full(30, 30.0)]  # another network unit from frame 30 on
    tracker = ScaleTracker(reset_after=3)
    fused = [tracker.update(s, s * 0.97, s * 1.03) for s in truth]
    assert [f.flag for f in fused[30:33]] == [GATED, GATED, MEASURED]
    assert fused[-1].scale == pytest.approx(30.0, rel=1e-3)
    smoothed = smooth_scales(truth, truth * 0.97, truth * 1.03)
    assert smoothed[10].scale == pytest.approx(20.0, rel=1e-3)  # no smoothing across the jump
    assert smoothed[-1].scale == pytest.approx(30.0, rel=1e-3)


def test_frames_before_the_first_road_are_filled_offline_only():
    scales = [np.nan, np.nan, 10.0, 10.0]
    online = ScaleTracker()
    first = [online.update(s) for s in scales]
    assert math.isnan(first[0].scale) and first[2].flag == MEASURED
    smoothed = smooth_scales(scales)
    assert smoothed[0].scale == pytest.approx(10.0) and smoothed[0].flag == FILLED


def test_bad_parameters_are_named():
    with pytest.raises(ValueError, match="drift"):
        ScaleTracker(drift=-1)
    with pytest.raises(ValueError, match="reset_after"):
        ScaleTracker(reset_after=0)


def test_the_calibrator_gives_an_interval_around_its_scale():
    from roadscale import RoadCalibrator
    from roadscale.synth import plane_scene

    scene = plane_scene(seed=3)
    noisy = scene.depth * np.random.default_rng(0).normal(1.0, 0.02, scene.depth.shape) / 20.0
    cal = RoadCalibrator().calibrate(noisy, scene.road_mask, scene.K)
    assert cal.ok and cal.scale_low < cal.scale < cal.scale_high
    assert cal.scale_high / cal.scale_low < 1.25  # the 0.05 floor: about +-8% at 90%
    tight = RoadCalibrator(interval_floor=0.0).calibrate(noisy, scene.road_mask, scene.K)
    assert tight.scale == cal.scale and tight.scale_high - tight.scale_low < cal.scale_high - cal.scale_low
    again = RoadCalibrator().calibrate(noisy, scene.road_mask, scene.K)
    assert (again.scale_low, again.scale_high) == (cal.scale_low, cal.scale_high)  # no randomness
    none = RoadCalibrator(interval_level=0).calibrate(noisy, scene.road_mask, scene.K)
    assert math.isnan(none.scale_low) and none.scale == cal.scale


def _online(scales, tracker):
    return [tracker.update(s, s * 0.95, s * 1.05) for s in scales]


def test_a_few_frames_far_off_do_not_move_the_sequence_but_a_long_run_does():
    # Frames 20-27 fitted consistently 3x too large (the road beside a truck): gated, not a restart.
    scales = np.full(80, 20.0)
    scales[20:28] = 60.0
    fused = _online(scales, ScaleTracker())
    assert all(f.flag == GATED for f in fused[20:28])
    assert all(f.scale == pytest.approx(20.0, rel=0.02) for f in fused)
    smoothed = smooth_scales(scales, scales * 0.95, scales * 1.05)
    assert all(f.scale == pytest.approx(20.0, rel=0.02) for f in smoothed)
    # The same 3x change lasting: after long_run frames in a row the filter follows it.
    fused = _online(np.r_[np.full(20, 20.0), np.full(40, 60.0)], ScaleTracker(long_run=30))
    assert fused[48].flag == GATED and fused[49].flag == MEASURED
    assert fused[-1].scale == pytest.approx(60.0, rel=1e-3)
