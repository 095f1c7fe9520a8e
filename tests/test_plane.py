import numpy as np
import pytest
from helpers import angle_deg, noisy_plane
from hypothesis import given, settings
from hypothesis import strategies as st

from roadscale import DegenerateFitError, fit_plane
from roadscale.plane import fit_plane_lstsq


@pytest.mark.parametrize(
    "method, outliers",
    [("lmeds", 0.3), ("lmeds", 0.4), ("lmeds", 0.5), ("ransac", 0.3), ("ransac", 0.5)],
)
def test_tilted_plane_recovered_under_noise_and_outliers(method, outliers):
    errors, offsets = [], []
    for seed in range(5):
        pts, normal, _ = noisy_plane(outlier_ratio=outliers, sigma=0.02, rng=seed)
        fit = fit_plane(pts, method=method, rng=seed)
        errors.append(angle_deg(fit.normal, normal))
        offsets.append(fit.offset / 1.65 - 1)
        assert fit.normal[1] > 0 and fit.offset > 0
    assert max(errors) < 0.05
    assert max(np.abs(offsets)) < 0.005


def test_inliers_and_scale_are_those_of_the_road(rng):
    pts, _, true_inliers = noisy_plane(outlier_ratio=0.3, sigma=0.02, rng=rng)
    fit = fit_plane(pts, rng=1)
    assert fit.residual_scale == pytest.approx(0.02, rel=0.15)
    assert np.mean(fit.inlier_mask[true_inliers]) > 0.97
    assert np.mean(fit.inlier_mask[~true_inliers]) < 0.01
    assert fit.inlier_ratio == pytest.approx(fit.num_inliers / len(pts))


def test_lmeds_is_as_accurate_as_least_squares_on_the_true_inliers():
    ratios = []
    for seed in range(20):
        pts, normal, inl = noisy_plane(rng=100 + seed)
        ours = angle_deg(fit_plane(pts, rng=seed).normal, normal)
        floor = angle_deg(fit_plane_lstsq(pts[inl]).normal, normal)
        ratios.append((ours, floor))
    ours, floor = np.array(ratios).T
    assert np.median(ours) <= 1.2 * np.median(floor)


def test_same_seed_same_fit_other_seed_other_sample():
    pts, _, _ = noisy_plane(rng=3)
    a = fit_plane(pts, rng=7)
    b = fit_plane(pts, rng=7)
    np.testing.assert_array_equal(a.normal, b.normal)
    np.testing.assert_array_equal(a.inlier_mask, b.inlier_mask)
    c = fit_plane(pts, rng=np.random.default_rng(8))
    assert angle_deg(a.normal, c.normal) < 0.05


def test_lstsq_is_exact_on_exact_points(rng):
    pts, normal, inl = noisy_plane(sigma=0.0, outlier_ratio=0.0, rng=rng)
    fit = fit_plane(pts, method="lstsq")
    assert angle_deg(fit.normal, normal) < 1e-6
    assert fit.offset == pytest.approx(1.65, rel=1e-9)


@settings(max_examples=30, deadline=None)
@given(k=st.floats(0.01, 100.0))
def test_fit_is_scale_equivariant(k):
    pts, _, _ = noisy_plane(n=800, rng=5)
    a = fit_plane(pts, rng=0)
    b = fit_plane(pts * k, rng=0)
    assert angle_deg(a.normal, b.normal) < 1e-3
    assert b.offset == pytest.approx(a.offset * k, rel=1e-3)


def test_plane_above_points_is_oriented_down_with_negative_offset(rng):
    pts, _, _ = noisy_plane(outlier_ratio=0.0, rng=rng)
    fit = fit_plane(pts * np.array([1.0, -1.0, 1.0]))  # mirror: a ceiling above the camera
    assert fit.normal[1] > 0 and fit.offset < 0


def test_degenerate_inputs_raise():
    line = np.outer(np.linspace(0, 10, 50), [1.0, 0.1, 2.0])
    with pytest.raises(DegenerateFitError):
        fit_plane(line)
    with pytest.raises(DegenerateFitError, match="at least 3"):
        fit_plane(np.zeros((2, 3)))
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        fit_plane(np.zeros((10, 2)))
    with pytest.raises(ValueError, match="non-finite"):
        fit_plane(np.array([[0, 0, 1.0], [1, 0, 1], [0, 1, np.nan]]))
    with pytest.raises(ValueError, match="method"):
        fit_plane(np.eye(3), method="hough")


def test_coefficients_are_the_ax_by_cz_d_form():
    points = noisy_plane(n=400, outlier_ratio=0.0, sigma=0.0, rng=np.random.default_rng(3))[0]
    fit = fit_plane(points, method="lstsq")
    a, b, c, d = fit.coefficients
    np.testing.assert_allclose(points @ np.array([a, b, c]) + d, 0.0, atol=1e-9)
    assert d == -fit.offset and d < 0  # a road below the camera: offset > 0, d < 0
    np.testing.assert_array_equal(fit.inlier_indices, np.arange(len(points)))
    assert fit.inliers is fit.inlier_mask  # the old name still reads the mask
