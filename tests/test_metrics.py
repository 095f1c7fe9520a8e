import numpy as np
import pytest

from roadscale.metrics import (
    compute_errors,
    evaluate_scaled,
    evaluation_mask,
    garg_crop_mask,
    mean_errors,
    median_scale,
    resize_bilinear,
    resize_prediction,
)


def test_errors_by_hand():
    gt = np.array([10.0, 20.0, 40.0, 5.0])
    pred = np.array([11.0, 18.0, 60.0, 5.0])
    e = compute_errors(gt, pred)
    assert e.abs_rel == pytest.approx(np.mean([0.1, 0.1, 0.5, 0.0]))
    assert e.sq_rel == pytest.approx(np.mean([1 / 10, 4 / 20, 400 / 40, 0]))
    assert e.rmse == pytest.approx(np.sqrt(np.mean([1, 4, 400, 0])))
    logs = np.log([10 / 11, 20 / 18, 40 / 60, 1.0])
    assert e.rmse_log == pytest.approx(np.sqrt(np.mean(logs**2)))
    # thresholds: 1.1, 1.111, 1.5, 1.0
    assert e.a1 == pytest.approx(0.75) and e.a2 == pytest.approx(1.0) and e.a3 == 1.0


def test_mean_over_frames_not_pixels():
    a = compute_errors(np.array([10.0]), np.array([12.0]))
    b = compute_errors(np.array([10.0, 10.0, 10.0]), np.array([10.0, 10.0, 10.0]))
    assert mean_errors([a, b]).abs_rel == pytest.approx(0.1)


def test_garg_crop_on_kitti_size():
    mask = garg_crop_mask((375, 1242))
    rows = np.flatnonzero(mask.any(axis=1))
    cols = np.flatnonzero(mask.any(axis=0))
    assert (rows[0], rows[-1] + 1, cols[0], cols[-1] + 1) == (153, 371, 44, 1197)


def test_evaluation_mask_caps_depth():
    gt = np.zeros((375, 1242))
    gt[200, 100] = 50.0
    gt[200, 101] = 80.0  # not < 80
    gt[200, 102] = 1e-3  # not > 1e-3
    gt[10, 100] = 10.0  # outside the crop
    mask = evaluation_mask(gt)
    assert mask.sum() == 1 and mask[200, 100]
    assert evaluation_mask(gt, crop=None).sum() == 2


def test_bilinear_resize_matches_torch_align_corners_false():
    torch = pytest.importorskip("torch")
    rng = np.random.default_rng(0)
    image = rng.random((192, 640))
    ours = resize_bilinear(image, (375, 1242))
    ref = torch.nn.functional.interpolate(
        torch.from_numpy(image)[None, None], size=(375, 1242), mode="bilinear", align_corners=False
    )[0, 0].numpy()
    np.testing.assert_allclose(ours, ref, atol=1e-12)


def test_prediction_is_resized_through_its_disparity():
    depth = np.array([[1.0, 4.0]])
    out = resize_prediction(depth, (1, 4))
    disparity = resize_bilinear(1.0 / depth, (1, 4))
    np.testing.assert_allclose(out, 1.0 / disparity)
    assert out[0, 1] < 2.5  # linear in disparity, not in depth


def test_median_scale_and_clamping():
    rng = np.random.default_rng(1)
    gt = np.zeros((375, 1242))
    mask = garg_crop_mask(gt.shape) & (rng.random(gt.shape) < 0.05)
    gt[mask] = rng.uniform(2, 79, mask.sum())
    pred = gt / 31.0
    assert median_scale(gt, pred) == pytest.approx(31.0)
    assert evaluate_scaled(gt, pred, 31.0).abs_rel == pytest.approx(0.0, abs=1e-12)
    # Far too large a scale: predictions clamp to 80 m.
    e = evaluate_scaled(gt, pred, 1e6)
    assert e.abs_rel == pytest.approx(np.mean((80 - gt[mask]) / gt[mask]))
    with pytest.raises(ValueError, match="positive"):
        evaluate_scaled(gt, pred, float("nan"))
