"""The synthetic world: its depth, poses, planes and files are exact and consistent."""

import csv
import filecmp
import json
import subprocess
import sys

import numpy as np
import pytest
import torch

from roadscale import RoadCalibrator
from roadscale.geometry import backproject, pitch_roll_from_normal
from roadscale.kitti import KittiFrames, read_split_file
from roadscale.synth import LABELS, SynthWorld, drive_folder, write_sequence


@pytest.fixture(scope="module")
def world():
    return SynthWorld(seed=5)


def _sample(image, u, v):
    t = torch.from_numpy(np.ascontiguousarray(image, dtype=np.float32))
    t = t.permute(2, 0, 1)[None] if t.ndim == 3 else t[None, None]
    h, w = image.shape[:2]
    grid = torch.from_numpy(np.stack([2 * u / (w - 1) - 1, 2 * v / (h - 1) - 1], -1).astype(np.float32))[None]
    out = torch.nn.functional.grid_sample(t, grid, mode="bilinear", align_corners=True)[0]
    return out.permute(1, 2, 0).numpy() if image.ndim == 3 else out[0].numpy()


def test_reprojection_with_true_depth_and_poses_reproduces_the_next_frame(world):
    a, b = world.render(10), world.render(11)
    points_b = backproject(b.depth, b.K)
    Ta, Tb = a.camera.pose, b.camera.pose
    points_a = (points_b @ Tb[:3, :3].T + Tb[:3, 3] - Ta[:3, 3]) @ Ta[:3, :3]
    z = points_a[..., 2]
    u = a.K[0, 0] * points_a[..., 0] / z + a.K[0, 2]
    v = a.K[1, 1] * points_a[..., 1] / z + a.K[1, 2]
    h, w = b.depth.shape
    inside = (b.depth > 0) & (z > 0.1) & (u >= 0) & (u <= w - 1) & (v >= 0) & (v <= h - 1)
    visible = inside & (np.abs(_sample(a.depth, u, v) - z) < 0.02 * z)  # not occluded in frame a
    assert visible.mean() > 0.8
    error = np.abs(_sample(a.rgb, u, v) - b.rgb) / 255.0
    identity = np.abs(a.rgb.astype(np.float32) - b.rgb) / 255.0
    assert error[visible].mean() < 0.015
    assert error[visible].mean() < 0.25 * identity[visible].mean()


def test_road_points_lie_on_the_stated_planes(world):
    for k in (0, 37):
        frame = world.render(k)
        road = frame.labels == LABELS["road"]
        points = backproject(frame.depth, frame.K, road)
        cam = frame.camera
        near = points[:, 2] < 8.0
        tangent = points[near] @ cam.road_normal_cam - cam.camera_height
        assert near.sum() > 1000 and np.abs(tangent).max() < 0.01  # the road curves: mm, not m
        # The sidewalk stands a kerb's height above the ground (its kerb faces are labelled sidewalk
        # too: they are the few points in between).
        walk = backproject(frame.depth, frame.K, frame.labels == LABELS["sidewalk"])
        world_points = walk @ cam.R_wc.T + cam.p_wc
        lift = world_points[:, 2] - world.ground_z(world_points[:, 0], world_points[:, 1])
        assert len(walk) > 100 and np.mean(np.abs(lift - 0.15) < 1e-3) > 0.5
        normal, offset = frame.window_plane
        window = (points[:, 2] < 30.0) & (np.abs(points[:, 0]) < 3.0)
        assert np.abs(points[window] @ normal - offset).max() < 0.01


def test_stated_height_pitch_and_roll_match_the_plane(world):
    pitches = []
    for k in range(0, 60, 3):
        cam = world.camera(k)
        assert abs(cam.camera_height - 1.65) < 0.05
        pitch, roll = pitch_roll_from_normal(cam.road_normal_cam)
        assert (pitch, roll) == pytest.approx((cam.pitch_deg, cam.roll_deg), abs=1e-9)
        assert abs(pitch) < 2.0 and abs(roll) < 2.0
        pitches.append(pitch)
        # The camera centre is camera_height above the road surface along its normal.
        down = cam.R_wc @ cam.road_normal_cam
        foot = cam.p_wc + cam.camera_height * down
        assert foot[2] == pytest.approx(world.ground_z(foot[0], foot[1]), abs=1e-4)
    assert np.std(pitches) > 0.1  # the suspension moves


def test_labels_depth_and_lidar_are_consistent(world):
    frame = world.render(3)
    sky = frame.labels == LABELS["sky"]
    assert sky.any() and np.all(frame.depth[sky] == 0) and np.all(frame.depth[~sky] > 0)
    assert set(np.unique(frame.labels)) <= set(LABELS.values())
    lidar = frame.lidar_depth > 0
    assert 0.05 < lidar.mean() < 0.25
    np.testing.assert_array_equal(frame.lidar_depth[lidar], frame.depth[lidar])


def test_same_seed_gives_identical_files(tmp_path):
    write_sequence(tmp_path / "a", seed=2, frames=3, shape=(96, 320), workers=1)
    write_sequence(tmp_path / "b", seed=2, frames=3, shape=(96, 320), workers=2)
    cmp = filecmp.dircmp(tmp_path / "a", tmp_path / "b")

    def same(c):
        return not (c.left_only or c.right_only or c.diff_files or c.funny_files) and all(
            same(s) for s in c.subdirs.values()
        )

    names = sorted(p.name for p in (tmp_path / "a" / drive_folder(2) / "image_02" / "data").iterdir())
    assert names == ["0000000000.png", "0000000001.png", "0000000002.png"]
    # Byte comparison of every file (dircmp is shallow by default: compare contents explicitly).
    for path in (tmp_path / "a").rglob("*"):
        if path.is_file():
            other = tmp_path / "b" / path.relative_to(tmp_path / "a")
            assert path.read_bytes() == other.read_bytes(), path
    assert same(cmp)
    write_sequence(tmp_path / "c", seed=3, frames=1, shape=(96, 320), workers=1)
    first = "image_02/data/0000000000.png"
    assert (tmp_path / "a" / drive_folder(2) / first).read_bytes() != (
        tmp_path / "c" / drive_folder(3) / first
    ).read_bytes()


def test_the_kitti_readers_and_evaluate_use_it_unchanged(tmp_path):
    entries = write_sequence(tmp_path, seed=4, frames=6, workers=1)
    frames = KittiFrames(read_split_file(tmp_path / "splits" / "synth_0004.txt"), raw_root=tmp_path)
    gt, source = frames.ground_truth(0)
    assert source == "proj_depth" and gt.shape == (192, 640)
    K = frames.calibration(0).K
    truth = [
        json.loads(line) for line in (tmp_path / drive_folder(4) / "truth.jsonl").read_text().splitlines()
    ]
    # The paper's method on the true depth / k with the true road labels recovers k * h / d_window.
    drive = tmp_path / drive_folder(4)
    from PIL import Image

    k = 23.0
    for i in range(len(entries)):
        depth = np.load(drive / "depth" / f"{i:010d}.npy") / k
        road = np.asarray(Image.open(drive / "semantic" / f"{i:010d}.png")) == LABELS["road"]
        cal = RoadCalibrator().calibrate(depth, road, K)
        expected = k * 1.65 / truth[i]["window_plane_offset"]
        assert cal.ok and cal.scale == pytest.approx(expected, rel=0.003)
        assert cal.pitch_deg == pytest.approx(truth[i]["pitch_deg"], abs=0.5)
    out = tmp_path / "eval"
    split = tmp_path / "splits" / "synth_0004.txt"
    proc = subprocess.run(
        [sys.executable, "-m", "roadscale", "evaluate", "--split", str(split), "--kitti-root", str(tmp_path),
         "--predictions", str(drive / "depth"), "--pred-kind", "depth",
         "--road-masks", str(drive / "semantic"), "--road-class", "0", "--out", str(out), "--no-ablations"],
        capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    with open(out / "per_frame.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 6 and all(r["road_ok"] == "True" for r in rows)
    assert all(float(r["gt_median_scale"]) == pytest.approx(1.0, abs=1e-6) for r in rows)


def test_a_truck_ahead_hides_the_road_only_in_its_frames():
    from roadscale.synth import SynthWorld

    plain, with_truck = SynthWorld(11), SynthWorld(11, truck_frames=(5, 8))
    inside, outside = with_truck.render(6, (96, 320)), with_truck.render(9, (96, 320))
    reference = plain.render(9, (96, 320))
    np.testing.assert_array_equal(outside.rgb, reference.rgb)  # the world is unchanged elsewhere
    np.testing.assert_array_equal(outside.depth, reference.depth)
    centre = inside.labels[60:, 130:190]
    assert np.mean(centre == 13) > 0.9  # the lane ahead is truck
    assert (inside.labels == 0).sum() < 0.7 * (plain.render(6, (96, 320)).labels == 0).sum()
    assert np.all(inside.depth[60:, 130:190] < 6.0)  # its rear face, 4 m ahead


def test_one_root_holds_several_cameras_a_date_folder_each(tmp_path):
    from roadscale.camera import Camera, read_camera_file

    wide = Camera(60.0, 60.0, 63.5, 35.5, 128, 72, camera_height=1.4, pitch_deg=2.0)
    first = write_sequence(tmp_path, seed=1, frames=2, shape=(32, 96), workers=1)
    again = write_sequence(tmp_path, seed=2, frames=2, shape=(32, 96), workers=1)  # the same camera
    other = write_sequence(tmp_path, seed=3, frames=2, camera=wide, workers=1)
    assert first[0].folder == drive_folder(1) and again[0].folder == drive_folder(2)
    assert other[0].folder == drive_folder(3, "2030_01_02")
    frames = KittiFrames(first + other, raw_root=tmp_path)
    assert frames.image_size(0) == (32, 96) and frames.image_size(2) == (72, 128)
    np.testing.assert_allclose(frames.calibration(2).K, wide.K)
    np.testing.assert_allclose(frames.calibration(0).K[0, 0], 0.58 * 96)
    assert frames.image(2).shape == (72, 128, 3)
    drive_camera = read_camera_file(tmp_path / other[0].folder / "camera.yaml")
    assert drive_camera.K.tolist() == wide.K.tolist() and drive_camera.pitch_deg == 2.0
    assert drive_camera.camera_height == 1.4
    with pytest.raises(Exception, match="seed 1 is rendered here with another camera"):
        write_sequence(tmp_path, seed=1, frames=1, camera=wide.resized((36, 64)), workers=1)
    with pytest.raises(Exception, match="seed 3 is rendered here with another camera"):  # a later date's
        write_sequence(tmp_path, seed=3, frames=1, shape=(32, 96), workers=1)
    assert read_split_file(tmp_path / "splits" / "synth_0003.txt") == other
