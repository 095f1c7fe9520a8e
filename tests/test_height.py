"""Camera height from speed: the road's homography, the motion in the depth's unit (PnP), the speed
files, the command."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from conftest import KITTI_RAW, MODELS, requires_shared

from roadscale.calibration.height import camera_height_from_motion
from roadscale.camera import read_camera_file
from roadscale.errors import InputError
from roadscale.geometry import intrinsics_from_normalized
from roadscale.geometry.intrinsics import MONODEPTH2_KITTI_K_NORMALIZED
from roadscale.odometry import SpeedTrack, depth_pnp_translation, read_speed, road_plane_motion
from roadscale.synth import SynthWorld

DRIVE23 = KITTI_RAW / "2011_09_26" / "2011_09_26_drive_0023_sync"


def test_the_height_is_speed_over_motion_times_the_plane_distance():
    rng = np.random.default_rng(0)
    unit = 0.05  # the network's unknown unit: depth units per metre
    driven = rng.uniform(0.8, 1.2, 20)
    estimate = camera_height_from_motion(driven, driven * unit, np.full(20, 1.5 * unit))
    assert estimate.camera_height == pytest.approx(1.5)
    assert estimate.low == pytest.approx(1.5) and estimate.high == pytest.approx(1.5)
    standing = camera_height_from_motion(np.r_[driven, 0.0], np.r_[driven * unit, 0.01], np.full(21, 0.075))
    assert standing.pairs_used == 20 and standing.pairs == 21  # a car standing still says nothing
    with pytest.raises(InputError, match="must move"):
        camera_height_from_motion([0.0, 0.0], [0.1, 0.1], [0.1, 0.1])


def test_pnp_on_exact_depth_recovers_the_metres_driven():
    world = SynthWorld(seed=331, speed=1.0)
    K = intrinsics_from_normalized(MONODEPTH2_KITTI_K_NORMALIZED, (192, 640))
    frames = [world.render(k, (192, 640), K, lidar=False) for k in range(8)]
    distances = []
    for a, b in zip(frames, frames[1:], strict=False):
        motion = depth_pnp_translation(a.rgb, b.rgb, a.depth, K)
        assert motion.ok, motion.reason
        distances.append(motion.distance)
    assert np.median(distances) == pytest.approx(1.0, rel=0.05)  # exact depth is in metres: 1 m a frame


DASHCAM = np.array([[700.0, 0.0, 639.5], [0.0, 700.0, 359.5], [0.0, 0.0, 1.0]])  # 1280x720


def test_the_road_homography_gives_the_translation_over_the_camera_height():
    world = SynthWorld(seed=333, speed=1.0, camera_height=1.45)
    frames = [world.render(k, (720, 1280), DASHCAM, lidar=False) for k in range(5)]
    for a, b in zip(frames, frames[1:], strict=False):
        road = (a.labels == 0) & (np.arange(720)[:, None] > 400)  # Cityscapes "road", the near part
        heights = []
        for guess in (1.0 / 1.2, 1.0 / 2.0):  # the nominal height only seeds the tracks
            motion = road_plane_motion(a.rgb, b.rgb, road, DASHCAM, guess_ratio=guess)
            assert motion.ok, motion.reason
            assert motion.normal[1] > 0.99 and motion.inliers >= 30
            heights.append(1.0 / motion.ratio)  # 1 m driven a frame
        truth = a.camera.camera_height
        assert heights[0] == pytest.approx(truth, rel=0.03)
        assert heights[1] == pytest.approx(heights[0], rel=0.015)
    flat = np.full((720, 1280, 3), 90, np.uint8)  # no texture: nothing to track, said so
    motion = road_plane_motion(flat, flat, road, DASHCAM, guess_ratio=0.6)
    assert not motion.ok and motion.reason == "too_few_tracks" and np.isnan(motion.ratio)


def test_camera_height_from_speed_on_a_synthetic_drive_is_within_two_percent(tmp_path):
    """The whole estimate on a drive of known height, the user's camera at the default 1.65 m."""
    from dataclasses import replace

    from roadscale.camera import Camera
    from roadscale.pipeline import MetricDepthPipeline
    from roadscale.pretrained import load_shipped_depth_model
    from roadscale.road_sources import road_source_from_spec
    from roadscale.runs.height import estimate_camera_height

    world = SynthWorld(seed=334, speed=0.9, camera_height=1.85)
    frames = [world.render(k, (720, 1280), DASHCAM, lidar=False) for k in range(10)]
    truth = float(np.median([f.camera.camera_height for f in frames]))
    camera = replace(Camera.from_K(DASHCAM, (720, 1280)), camera_height=1.65)
    pipeline = MetricDepthPipeline(load_shipped_depth_model(), road_source_from_spec("ground"), camera)
    speed = SpeedTrack(np.array([0.0, 2.0]), np.array([9.0, 9.0]))  # 0.9 m a frame at 10 frames/s
    drive = [(f"{k}", 0.1 * k, f.rgb) for k, f in enumerate(frames)]
    estimate, rows = estimate_camera_height(pipeline, drive, speed)
    assert estimate.pairs_used == 9, [r.reason for r in rows]
    assert estimate.camera_height == pytest.approx(truth, rel=0.02)
    assert estimate.low <= estimate.camera_height <= estimate.high
    assert all(r.plane_offset == 1.0 and r.distance_m == pytest.approx(0.9) for r in rows)
    # The depth-unit way (PnP on the predicted depth, times the road plane's distance in that unit)
    # still runs on request; with this network's depth it lands far off (docs/evaluation.md).
    pnp, pnp_rows = estimate_camera_height(pipeline, drive, speed, motion="pnp")
    assert pnp.pairs_used >= 7 and all(r.plane_offset != 1.0 for r in pnp_rows if not r.reason)
    # Each interval holds the method's error measured on the benchmark drives, not only the pairs'
    # spread: PnP's lands far from the truth and its interval still holds it.
    from roadscale.runs.height import MOTIONS

    for result, name in ((estimate, "homography"), (pnp, "pnp")):
        e_low, e_high = MOTIONS[name].measured_error
        assert result.method_error == (e_low, e_high)
        assert result.low == pytest.approx(result.sampling_low / (1 + e_high))
        assert result.high == pytest.approx(result.sampling_high / (1 + e_low))
        assert result.low < result.sampling_low <= result.camera_height <= result.sampling_high < result.high
        assert result.low <= truth <= result.high, (name, result.low, truth, result.high)
    with pytest.raises(ValueError, match="motion"):
        estimate_camera_height(pipeline, [], speed, motion="flow")


def test_calibrate_height_on_a_video_with_a_speed_csv_writes_the_measured_camera(tmp_path):
    """A dashcam owner's way: an MP4, a speed CSV from the video's start, a camera file without height."""
    from roadscale.io.video import write_mp4
    from roadscale.pretrained import shipped_model_folder

    K = np.array([[518.0, 0.0, 319.5], [0.0, 518.0, 239.5], [0.0, 0.0, 1.0]])  # 640x480
    world = SynthWorld(seed=335, speed=1.0, camera_height=1.25)
    frames = [world.render(k, (480, 640), K, lidar=False) for k in range(12)]
    truth = float(np.median([f.camera.camera_height for f in frames]))
    write_mp4(tmp_path / "drive.mp4", (f.rgb for f in frames), 10.0)
    (tmp_path / "speed.csv").write_text("time,speed\n0,10\n2,10\n")
    (tmp_path / "cam.yaml").write_text("width: 640\nheight: 480\nfx: 518.0\nfy: 518.0\ncx: 319.5\ncy: 239.5\n"
                                       "pitch_deg: 0.0\n")  # fmt: skip
    out = tmp_path / "measured.yaml"

    def calibrate_height(speed_csv: str, *options: str):
        return subprocess.run(
            [sys.executable, "-m", "roadscale", "calibrate-height", str(tmp_path / "drive.mp4"), "--speed",
             str(tmp_path / speed_csv), "--camera", str(tmp_path / "cam.yaml"), "--depth-model",
             str(shipped_model_folder()), "-o", str(out), *options],
            capture_output=True, text=True, timeout=300,
        )  # fmt: skip

    proc = calibrate_height("speed.csv")
    assert proc.returncode == 0, proc.stderr
    assert "frame pairs" in proc.stdout
    assert "the interval includes homography's error on six synthetic drives and KITTI 0023" in proc.stdout
    assert "pairs: frames 1 apart, about 1.00 m of driving a pair at the median 10.0 m/s\n" in proc.stdout
    measured = read_camera_file(out)
    assert measured.camera_height == pytest.approx(truth, rel=0.03)  # the default guess was 1.65 m
    assert (measured.width, measured.height, measured.fx) == (640, 480, 518.0)
    # Bad speed files: one line each, before the network runs, and no camera file written.
    out.unlink()
    for name, text, fragment in [
        ("short.csv", "time,speed\n0,10\n0.5,10\n", "short.csv covers 0.000-0.500 s, the frames 0.000-1.200"),
        ("late.csv", "time,speed\n0.4,10\n2,10\n", "late.csv covers 0.400-2.000 s, the frames 0.000-1.200"),
        ("standing.csv", "time,speed\n0,0\n2,0\n", "the car must move"),
    ]:
        (tmp_path / name).write_text(text)
        proc = calibrate_height(name)
        lines = proc.stderr.strip().splitlines()
        assert proc.returncode == 2 and fragment in lines[-1] and "Traceback" not in proc.stderr, proc.stderr
        assert not out.exists()
    # A speed log that starts late: --start takes the part of the video it covers.
    proc = calibrate_height("late.csv", "--start", "0.4")
    assert proc.returncode == 0, proc.stderr
    assert "of 7 frame pairs" in proc.stdout, proc.stdout  # frames 0.4-1.1 s
    assert read_camera_file(out).camera_height == pytest.approx(truth, rel=0.04)
    # 2 m a pair is outside what was measured: the run says so and which --every would do (here
    # the road's tracks are lost at that gap: no pair gives a height, one line, nothing written).
    out.unlink()
    proc = calibrate_height("speed.csv", "--every", "2", "--end", "0.7")  # frames 0, 0.2, ..., 0.6 s
    assert "frames 2 apart, about 2.00 m" in proc.stdout, proc.stdout
    assert "measured with 0.6-1.5 m a pair: --every 1 gives about 1 m" in proc.stdout
    assert proc.returncode == 2 and "only 0 of 3 frame pairs give a height" in proc.stderr
    assert not out.exists()


def test_speed_files(tmp_path):
    csv = tmp_path / "speed.csv"
    csv.write_text("time,speed\n0,10\n1,12\n")
    track = read_speed(csv)
    assert track.distance(0.0, 1.0) == pytest.approx(11.0)
    assert track.distance(0.25, 0.75) == pytest.approx(5.5)
    csv.write_text("\ufefftime,speed_kmh\n0,36\n1,43.2\n")  # a spreadsheet's byte-order mark, km/h
    assert read_speed(csv).distance(0.0, 1.0) == pytest.approx(11.0)
    csv.write_text("time,speed_mph\n0,10\n1,10\n")
    assert read_speed(csv).distance(0.0, 1.0) == pytest.approx(4.4704)
    # A European spreadsheet (';' and decimal commas), a logger's tabs, a header with spaces and capitals.
    for text in ("time;speed\n0;10,5\n1;11,5\n", "Time\t Speed \n0\t10.5\n\n1\t11.5\n"):
        csv.write_text(text)
        assert read_speed(csv).distance(0.0, 1.0) == pytest.approx(11.0)
    cases = [("t,v\n0,1\n1,1\n", "a time column"), ("time,speed\n0,1\n0,1\n", "increase"),
             ("time,speed\n0,-1\n1,1\n", ">= 0"), ("time,speed\n0,x\n1,1\n", "line 2: time and speed"),
             ("time,speed\n0,1\n1\n", "line 3"), ("time,speed\n0,100\n1,120\n", "speed_kmh"),
             ("time,speed\n0,1\n\n1,nan\n", "line 4: time and speed must be finite"),
             (b"\x89PNG\r\n\x1a\n\xff\xfe", "not a CSV")]  # fmt: skip
    for text, fragment in cases:
        csv.write_bytes(text if isinstance(text, bytes) else text.encode())
        with pytest.raises(InputError, match=fragment):
            read_speed(csv)
    csv.write_text("time,speed\n0,10\n1,12\n")
    with pytest.raises(InputError, match="covers"):
        read_speed(csv).distance(0.0, 5.0)


@requires_shared
def test_calibrate_height_on_drive_0023_with_its_oxts_writes_a_camera_predict_reads(tmp_path):
    out = tmp_path / "cam.yaml"
    model = ["--depth-model", str(MODELS / "rtmonodepth-s" / "mono_640x192")]
    command = [sys.executable, "-m", "roadscale", "calibrate-height", str(DRIVE23)]
    proc = subprocess.run([*command, "--speed", str(DRIVE23 / "oxts"), *model, "-o", str(out)],
                          capture_output=True, text=True, timeout=300)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert "from 6 of 6 frame pairs" in proc.stdout
    camera = read_camera_file(out)
    # The LiDAR's ground plane lies 1.62-1.68 m below the camera on drive 0060's scans (KITTI
    # publishes 1.65 m); the road's homography over 7 frames gives about 2% less (docs/evaluation.md).
    assert 1.60 < camera.camera_height < 1.70
    assert camera.size == (375, 1242)
    bad = subprocess.run([*command, "--speed", str(tmp_path / "no.csv"), *model], capture_output=True,
                         text=True, timeout=300)  # fmt: skip
    assert bad.returncode == 2 and "no.csv" in bad.stderr and len(bad.stderr.strip().splitlines()) == 1


def test_a_pose_network_s_translation_is_the_motion_when_given(tmp_path):
    import torch

    from roadscale.camera import Camera
    from roadscale.networks import load_pose_model, new_pose_model, save_pose_model
    from roadscale.odometry import SpeedTrack
    from roadscale.pipeline import MetricDepthPipeline
    from roadscale.pretrained import load_shipped_depth_model
    from roadscale.road_sources import road_source_from_spec
    from roadscale.runs.height import estimate_camera_height

    pose = new_pose_model(18).eval()
    last = pose.decoder.net[3]
    with torch.no_grad():  # a pose network that always says: 0.1 depth units forward
        last.weight.zero_()
        last.bias.zero_()
        last.bias[5] = 10.0  # 0.01 x 10 = 0.1 on z, the first frame's translation
    save_pose_model(tmp_path / "pose", pose)
    K = intrinsics_from_normalized(MONODEPTH2_KITTI_K_NORMALIZED, (192, 640))
    camera = Camera.from_K(K, (192, 640))
    world = SynthWorld(seed=332)
    frames = [(f"{k}", 0.1 * k, world.render(k, (192, 640), K, lidar=False).rgb) for k in range(5)]
    pipeline = MetricDepthPipeline(load_shipped_depth_model(), road_source_from_spec("ground"), camera)
    speed = SpeedTrack(np.array([0.0, 1.0]), np.array([10.0, 10.0]))
    estimate, rows = estimate_camera_height(
        pipeline, frames, speed, pose_model=load_pose_model(tmp_path / "pose")
    )
    for row in rows:
        assert row.translation == pytest.approx(0.1, rel=1e-5) and row.distance_m == pytest.approx(1.0)
        assert row.camera_height == pytest.approx(1.0 / 0.1 * row.plane_offset)
    assert estimate.camera_height == pytest.approx(np.median([r.camera_height for r in rows]))
