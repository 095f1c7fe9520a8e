"""KITTI readers and Velodyne ground truth on the real frames in ../shared."""

from collections import Counter

import numpy as np
import pytest
from conftest import KITTI_OBJECT, KITTI_RAW, requires_shared
from PIL import Image

from roadscale.io import InputError
from roadscale.kitti import (
    KittiRawLayout,
    generate_depth_map,
    generate_depth_map_object,
    load_object_calibration,
    load_raw_calibration,
    load_velodyne_points,
    read_calib_file,
    read_split_file,
)

DATE = KITTI_RAW / "2011_09_26"
DRIVE60 = DATE / "2011_09_26_drive_0060_sync"


def reference_depth_map(calib, points, vel_depth=True):
    """The reference rule written as plainly as the original (loops, Counter), for comparison."""
    P = calib.velo_to_image
    h, w = calib.image_size
    velo = points.astype(np.float64).copy()
    velo[:, 3] = 1.0
    velo = velo[velo[:, 0] >= 0]
    pts = (P @ velo.T).T
    pts[:, :2] = pts[:, :2] / pts[:, 2][:, None]
    if vel_depth:
        pts[:, 2] = velo[:, 0]
    pts[:, 0] = np.round(pts[:, 0]) - 1
    pts[:, 1] = np.round(pts[:, 1]) - 1
    keep = (pts[:, 0] >= 0) & (pts[:, 1] >= 0) & (pts[:, 0] < w) & (pts[:, 1] < h)
    pts = pts[keep]
    depth = np.zeros((h, w))
    for x, y, d in pts:  # later points overwrite earlier ones
        depth[int(y), int(x)] = d
    inds = pts[:, 1] * (w - 1) + pts[:, 0] - 1
    for dd, count in Counter(inds).items():
        if count > 1:
            members = np.where(inds == dd)[0]
            depth[int(pts[members[0], 1]), int(pts[members[0], 0])] = pts[members, 2].min()
    depth[depth < 0] = 0
    return depth


@requires_shared
@pytest.mark.parametrize("frame", [0, 17, 39])
@pytest.mark.parametrize("vel_depth", [True, False])
def test_raw_ground_truth_equals_the_reference_rule(frame, vel_depth):
    velo_path = DRIVE60 / "velodyne_points" / "data" / f"{frame:010d}.bin"
    depth = generate_depth_map(DATE, velo_path, cam=2, vel_depth=vel_depth)
    assert depth.shape == (375, 1242)
    ref = reference_depth_map(load_raw_calibration(DATE, 2), load_velodyne_points(velo_path), vel_depth)
    np.testing.assert_array_equal(depth, ref)
    assert 12000 < np.count_nonzero(depth) < 25000  # a HDL-64 scan covers ~4% of the image
    assert depth.max() < 120


@requires_shared
def test_raw_ground_truth_valid_pixel_count_frame0():
    depth = generate_depth_map(DATE, DRIVE60 / "velodyne_points" / "data" / "0000000000.bin")
    assert np.count_nonzero(depth) == 16340


@requires_shared
@pytest.mark.parametrize("frame, size", [("000000", (370, 1224)), ("000001", (375, 1242))])
def test_object_ground_truth_has_the_image_size(frame, size):
    with Image.open(KITTI_OBJECT / "image_2" / f"{frame}.png") as im:
        assert (im.height, im.width) == size
    calib_path = KITTI_OBJECT / "calib" / f"{frame}.txt"
    velo_path = KITTI_OBJECT / "velodyne" / f"{frame}.bin"
    depth = generate_depth_map_object(calib_path, velo_path, size)
    assert depth.shape == size
    ref = reference_depth_map(load_object_calibration(calib_path, size), load_velodyne_points(velo_path))
    np.testing.assert_array_equal(depth, ref)
    assert np.count_nonzero(depth) == {"000000": 20280, "000001": 18646}[frame]


@requires_shared
def test_intrinsics_match_the_calibration_file():
    raw = read_calib_file(DATE / "calib_cam_to_cam.txt")
    for cam in (2, 3):
        calib = load_raw_calibration(DATE, cam)
        np.testing.assert_array_equal(calib.K, raw[f"P_rect_0{cam}"].reshape(3, 4)[:, :3])
        assert calib.image_size == (375, 1242)
    K = load_raw_calibration(DATE, 2).K_for((192, 640))
    assert K[0, 0] == pytest.approx(7.215377e02 * 640 / 1242)
    assert K[1, 1] == pytest.approx(7.215377e02 * 192 / 375)
    obj = load_object_calibration(KITTI_OBJECT / "calib" / "000000.txt", (370, 1224))
    assert obj.K[0, 0] == pytest.approx(707.0493) and obj.K[0, 2] == pytest.approx(604.0814)


@requires_shared
def test_lidar_road_is_below_the_camera_at_about_the_paper_height():
    # Velodyne points in camera 2's rectified frame: the road is ~1.65 m below (Y down).
    calib = load_raw_calibration(DATE, 2)
    velo = load_velodyne_points(DRIVE60 / "velodyne_points" / "data" / "0000000000.bin")
    homog = np.column_stack([velo[:, :3], np.ones(len(velo))])
    cam = (homog @ calib.velo_to_rect_camera.T)[:, :3]
    near = (cam[:, 2] > 3) & (cam[:, 2] < 15) & (np.abs(cam[:, 0]) < 2)
    assert 1.5 < np.percentile(cam[near, 1], 95) < 1.8


@requires_shared
def test_eigen_split_file_reads():
    entries = read_split_file(KITTI_RAW.parent / "splits" / "eigen" / "test_files.txt")
    assert len(entries) == 697
    assert entries[0].folder == "2011_09_26/2011_09_26_drive_0002_sync"
    assert entries[0].frame == 69 and entries[0].side == "l" and entries[0].camera == 2


def test_bad_files_give_one_line_errors(tmp_path):
    truncated = tmp_path / "0000000000.bin"
    truncated.write_bytes(b"\0" * 30)
    with pytest.raises(InputError, match="truncated"):
        load_velodyne_points(truncated)
    (tmp_path / "calib_cam_to_cam.txt").write_text("R_rect_00: 1 0 0 0 1 0 0 0 1\nS_rect_02: 1242 375\n")
    (tmp_path / "calib_velo_to_cam.txt").write_text("R: 1 0 0 0 1 0 0 0 1\nT: 0 0 0\n")
    with pytest.raises(InputError, match="no P_rect_02"):
        load_raw_calibration(tmp_path, 2)
    split = tmp_path / "split.txt"
    split.write_text("2011_09_26/2011_09_26_drive_0001_sync 0000000005 x\n")
    with pytest.raises(InputError, match="split.txt:1: side"):
        read_split_file(split)
    split.write_text("2011_09_26/2011_09_26_drive_0001_sync 5 l\n")
    layout = KittiRawLayout(tmp_path)
    with pytest.raises(InputError, match="no image"):
        layout.image_path(read_split_file(split)[0])
