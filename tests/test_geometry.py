import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from roadscale.geometry import (
    MONODEPTH2_KITTI_K_NORMALIZED,
    as_intrinsics,
    backproject,
    flat_road_window,
    flat_road_xz,
    intrinsics_from_normalized,
    intrinsics_to_normalized,
    normal_from_pitch_roll,
    pitch_roll_from_normal,
    project,
    rescale_intrinsics,
    tilt_from_vertical,
)

K_KITTI = np.array([[721.5377, 0.0, 609.5593], [0.0, 721.5377, 172.854], [0.0, 0.0, 1.0]])


def test_monodepth2_normalised_intrinsics_at_640x192():
    K = intrinsics_from_normalized(MONODEPTH2_KITTI_K_NORMALIZED, (192, 640))
    np.testing.assert_allclose(K, [[0.58 * 640, 0, 320], [0, 1.92 * 192, 96], [0, 0, 1]])
    np.testing.assert_allclose(intrinsics_to_normalized(K, (192, 640)), MONODEPTH2_KITTI_K_NORMALIZED)


def test_rescale_maps_pixel_edges_to_pixel_edges():
    K = rescale_intrinsics(K_KITTI, (375, 1242), (192, 640))
    sx, sy = 640 / 1242, 192 / 375
    np.testing.assert_allclose(K[0, 0], 721.5377 * sx)
    np.testing.assert_allclose(K[1, 1], 721.5377 * sy)
    # The image's left edge (u = -0.5) stays the left edge; so does the right edge.
    np.testing.assert_allclose((-0.5 - K_KITTI[0, 2]) / K_KITTI[0, 0], (-0.5 - K[0, 2]) / K[0, 0])
    right0 = (1241.5 - K_KITTI[0, 2]) / K_KITTI[0, 0]
    np.testing.assert_allclose(right0, (639.5 - K[0, 2]) / K[0, 0])
    back = rescale_intrinsics(K, (192, 640), (375, 1242))
    np.testing.assert_allclose(back, K_KITTI, atol=1e-9)


@pytest.mark.parametrize(
    "bad, message",
    [
        (np.full((3, 3), np.nan), "non-finite"),
        (np.eye(2), "3x3"),
        (np.diag([-1.0, 1.0, 1.0]), "positive focal"),
        (np.array([[1.0, 0, 0], [0, 1, 0], [0, 1, 1]]), "last row"),
    ],
)
def test_bad_intrinsics_raise_clearly(bad, message):
    with pytest.raises(ValueError, match=message):
        as_intrinsics(bad)


@settings(max_examples=50, deadline=None)
@given(
    x=st.floats(-20, 20),
    y=st.floats(-5, 5),
    z=st.floats(0.5, 100),
)
def test_backproject_inverts_project(x, y, z):
    K = rescale_intrinsics(K_KITTI, (375, 1242), (192, 640))
    u, v = project(np.array([x, y, z]), K)
    # Build a depth map holding z at the nearest pixel and check the ray through (u, v).
    depth = np.full((1, 1), z)
    K_local = K.copy()
    K_local[0, 2] -= u  # move the principal point so that (u, v) is pixel (0, 0)
    K_local[1, 2] -= v
    p = backproject(depth, K_local)[0, 0]
    np.testing.assert_allclose(p, [x, y, z], rtol=1e-9, atol=1e-9)


def test_backproject_with_mask_matches_full_map(rng):
    depth = rng.uniform(1, 50, (12, 17))
    mask = rng.random((12, 17)) < 0.4
    full = backproject(depth, K_KITTI)
    np.testing.assert_allclose(backproject(depth, K_KITTI, mask), full[mask])
    assert full.shape == (12, 17, 3)
    np.testing.assert_allclose(full[..., 2], depth)


@settings(max_examples=50, deadline=None)
@given(X=st.floats(-8, 8), Z=st.floats(2, 80), h=st.floats(0.5, 3.0))
def test_flat_road_prior_finds_the_road_point_of_its_pixel(X, Z, h):
    K = K_KITTI
    u, v = project(np.array([X, h, Z]), K)
    K_shift = K.copy()
    K_shift[0, 2] -= u
    K_shift[1, 2] -= v
    xz = flat_road_xz(K_shift, (1, 1), h)[0, 0]
    np.testing.assert_allclose(xz, [X, Z], rtol=1e-9, atol=1e-9)


def test_pixels_above_the_horizon_have_no_road_position():
    xz = flat_road_xz(K_KITTI, (375, 1242), 1.65)
    horizon_row = K_KITTI[1, 2]
    rows = np.arange(375)
    assert np.isnan(xz[rows <= horizon_row]).all()
    assert np.isfinite(xz[rows > horizon_row + 1]).all()


def test_window_matches_its_definition():
    shape = (192, 640)
    K = rescale_intrinsics(K_KITTI, (375, 1242), shape)
    xz = flat_road_xz(K, shape, 1.65)
    with np.errstate(invalid="ignore"):
        expected = (np.abs(xz[..., 0]) < 3.0) & (xz[..., 1] < 30.0)
    window = flat_road_window(K, shape, 1.65, 30.0, 3.0)
    np.testing.assert_array_equal(window, expected)
    assert 1000 < window.sum() < 0.25 * window.size


@pytest.mark.parametrize("h", [0.0, -1.0, np.nan])
def test_non_positive_height_raises(h):
    with pytest.raises(ValueError, match="camera height"):
        flat_road_xz(K_KITTI, (10, 10), h)


@settings(max_examples=100, deadline=None)
@given(pitch=st.floats(-30, 30), roll=st.floats(-30, 30))
def test_pitch_roll_round_trip(pitch, roll):
    n = normal_from_pitch_roll(pitch, roll)
    assert abs(np.linalg.norm(n) - 1) < 1e-12
    p, r = pitch_roll_from_normal(n)
    assert abs(p - pitch) < 1e-9 and abs(r - roll) < 1e-9
    assert tilt_from_vertical(n) <= abs(pitch) + abs(roll) + 1e-9


def test_pitch_sign_camera_looking_down_sees_the_horizon_above_centre():
    # Horizon: rays parallel to the road, n . (x, y, 1) = 0.
    n = normal_from_pitch_roll(5.0, 0.0)
    horizon_y = -n[2] / n[1]
    assert horizon_y < 0  # above the principal point: the camera looks down


def test_pitch_sign_matches_a_physical_rotation():
    # Rotate a level camera down by 3 degrees about its X axis: its forward axis
    # gains a downward component, so world-down seen from the camera has +Z.
    t = np.radians(3.0)
    cam_z_in_world = np.array([0.0, np.sin(t), np.cos(t)])
    cam_y_in_world = np.array([0.0, np.cos(t), -np.sin(t)])
    cam_x_in_world = np.array([1.0, 0.0, 0.0])
    R_world_from_cam = np.stack([cam_x_in_world, cam_y_in_world, cam_z_in_world], axis=1)
    down_in_cam = R_world_from_cam.T @ np.array([0.0, 1.0, 0.0])
    pitch, roll = pitch_roll_from_normal(down_in_cam)
    assert pitch == pytest.approx(3.0) and roll == pytest.approx(0.0, abs=1e-12)


def test_roll_sign_right_side_down():
    # Rotate the camera clockwise (seen from behind) so its +X axis points partly down.
    t = np.radians(2.0)
    cam_x_in_world = np.array([np.cos(t), np.sin(t), 0.0])
    cam_y_in_world = np.array([-np.sin(t), np.cos(t), 0.0])
    cam_z_in_world = np.array([0.0, 0.0, 1.0])
    R_world_from_cam = np.stack([cam_x_in_world, cam_y_in_world, cam_z_in_world], axis=1)
    down_in_cam = R_world_from_cam.T @ np.array([0.0, 1.0, 0.0])
    pitch, roll = pitch_roll_from_normal(down_in_cam)
    assert roll == pytest.approx(2.0) and pitch == pytest.approx(0.0, abs=1e-12)
    # ... and the horizon is then higher on the image's right than on its left.
    n = down_in_cam
    y_left = -(n[0] * -1.0 + n[2]) / n[1]
    y_right = -(n[0] * 1.0 + n[2]) / n[1]
    assert y_right < y_left


def test_a_mounted_cameras_window_covers_the_same_patch_of_road():
    from roadscale.geometry import RoadWindow, road_axes
    from roadscale.geometry.road_prior import level_road_scale

    K = np.array([[700.0, 0, 639.5], [0, 700.0, 359.5], [0, 0, 1]])
    shape = (720, 1280)
    level = RoadWindow(1.3).mask(K, shape)
    assert np.array_equal(RoadWindow(1.3, pitch_deg=0.0, roll_deg=0.0).mask(K, shape), level)
    for pitch, roll in ((3.0, 0.0), (-2.0, 1.5)):
        window = RoadWindow(1.3, pitch_deg=pitch, roll_deg=roll).mask(K, shape)
        right, down, forward = road_axes(pitch, roll)
        v, u = np.nonzero(window)
        rays = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones(len(u))], -1)
        points = rays * (1.3 / (rays @ down))[:, None]  # where each ray meets the mounted road
        ahead, across = points @ forward, points @ right
        assert ahead.max() < 30 and ahead.max() > 28 and np.abs(across).max() < 3
        # The same road points in metres would be found by a level camera's window of a level road.
        assert abs(len(u) / level.sum() - 1) < 0.35
        # The level-road scale of a mounted camera's road at twice the metric depth is 1/2.
        depth = 2.0 * points[:, 2]
        scale = level_road_scale(v.astype(float), depth, K, 1.3, u.astype(float), pitch, roll)
        assert abs(scale - 0.5) < 1e-9


@settings(max_examples=300, deadline=None)
@given(
    fx=st.floats(20, 3000),
    fy=st.floats(20, 3000),
    cx=st.one_of(st.floats(-50, 1300), st.integers(0, 640).map(float)),
    cy=st.floats(-50, 400),
    rows=st.integers(1, 200),
    cols=st.integers(1, 700),
    h=st.floats(0.3, 5.0),
    distance=st.floats(1.0, 100.0),
    lateral=st.floats(0.1, 10.0),
)
def test_window_indices_are_the_masks_pixels(fx, fy, cx, cy, rows, cols, h, distance, lateral):
    from roadscale.geometry.road_prior import flat_road_window_indices

    K = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
    mask = flat_road_window(K, (rows, cols), h, distance, lateral)
    indices = flat_road_window_indices(K, (rows, cols), h, distance, lateral)
    assert np.array_equal(indices, np.flatnonzero(mask))
