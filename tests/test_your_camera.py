"""Your camera, your video, as real processes: every camera-file format, several cameras in one run,
video input, full-resolution depth, PLY point clouds, the metric-depth MP4, official weights, bad input."""

from __future__ import annotations

import csv
import hashlib
import json
import os
import re
import subprocess
import sys
import zipfile
from dataclasses import replace
from pathlib import Path

import av
import numpy as np
import pytest
from conftest import KITTI_RAW, MODELS, requires_shared
from PIL import Image

from roadscale.camera import Camera, read_camera_file, write_camera_file
from roadscale.io import read_rgb
from roadscale.io.video import write_mp4
from roadscale.pretrained import shipped_model_folder
from roadscale.synth import SynthWorld

SHIPPED = shipped_model_folder()
DRIVE23 = KITTI_RAW / "2011_09_26" / "2011_09_26_drive_0023_sync"
RTMONO = MODELS / "rtmonodepth-s" / "mono_640x192"
DASHCAM = Camera(300.0, 300.0, 239.5, 134.5, 480, 270, camera_height=1.4, pitch_deg=2.0)


def _run(*args, env=None):
    return subprocess.run([sys.executable, "-m", "roadscale", "predict", *map(str, args)],
                          capture_output=True, text=True, timeout=600, env=env)  # fmt: skip


def _rows(out: Path) -> list[dict]:
    with open(out / "calibration.csv") as f:
        return list(csv.DictReader(f))


def _one_line_error(proc, fragment, out: Path, written: bool = False, logged: int = 3):
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and fragment in lines[0] and "Traceback" not in proc.stderr, proc.stderr
    if not written:
        assert not out.exists(), "nothing may be written on bad input"
        return
    # Found mid-video: the batches before it are finished and logged (resumable), no table, no temp file.
    names = [json.loads(line)["name"] for line in (out / "frames.jsonl").read_text().splitlines()]
    assert len(names) == logged
    assert all((out / "vis" / f"{name}.png").is_file() for name in names)
    assert not (out / "calibration.csv").exists() and not list(out.rglob(".*.tmp"))


@pytest.fixture(scope="module")
def drive_video(tmp_path_factory):
    """A 12-frame synthetic drive seen by a 480x270 dashcam pitched 2 deg down, as an MP4 at 10 fps,
    with its camera file beside it."""
    folder = tmp_path_factory.mktemp("video")
    world = SynthWorld(seed=305, mount_pitch_deg=DASHCAM.pitch_deg, camera_height=DASHCAM.camera_height)
    frames = [world.render(k, DASHCAM.size, DASHCAM.K, lidar=False).rgb for k in range(12)]
    write_mp4(folder / "drive.mp4", frames, fps=10.0, crf=12)
    write_camera_file(folder / "drive.yaml", DASHCAM)
    return folder / "drive.mp4"


def test_video_in_depth_point_clouds_and_the_metric_depth_video_out(drive_video, tmp_path):
    out, movie = tmp_path / "out", tmp_path / "depth.mp4"
    proc = _run(drive_video, "--depth-model", SHIPPED, "-o", out, "--every", "2", "--start", "0.2",
                "--end", "1.05", "--pointcloud", "--pointcloud-every", "2", "--video-out", movie)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    rows = _rows(out)
    # Frames 2, 4, ..., 10 (0.2 s to 1.0 s; --end 1.05 excludes frame 11), their times in the CSV.
    assert [int(r["frame_index"]) for r in rows] == [2, 4, 6, 8, 10]
    assert [round(float(r["timestamp"]), 3) for r in rows] == [0.2, 0.4, 0.6, 0.8, 1.0]
    assert all(r["camera"].endswith("drive.yaml") for r in rows)
    ok = [r for r in rows if r["ok"] == "True"]
    assert len(ok) >= 4
    for r in ok:
        depth = np.load(out / "depth" / f"{r['frame']}.npy")
        assert depth.shape == (270, 480) and depth.dtype == np.float32  # the input's own resolution
        assert np.isnan(depth).any() and np.isfinite(depth).mean() > 0.5  # cropped rows have no depth
        png = np.asarray(Image.open(out / "depth" / f"{r['frame']}.png"))  # KITTI's 16-bit: 0 is none
        assert (png[np.isnan(depth)] == 0).all() and (png[np.isfinite(depth)] > 0).all()
    from plyfile import PlyData

    plys = sorted((out / "pointcloud").glob("*.ply"))
    assert [p.stem for p in plys] == [
        r["frame"] for i, r in enumerate(rows) if i % 2 == 0 and r["ok"] == "True"
    ]
    vertex = PlyData.read(str(plys[0]))["vertex"]
    z = np.asarray(vertex["z"])
    assert vertex.count > 1000 and (z > 0).all() and z.max() <= 80.0  # the sky is left out (80 m)
    npy = np.load(out / "depth" / f"{plys[0].stem}.npy")
    assert np.nanmax(npy) > 80.0  # there was depth beyond it to leave out
    assert {p.name for p in vertex.properties} == {"x", "y", "z", "red", "green", "blue"}
    with av.open(str(movie)) as container:
        decoded = [f.to_ndarray(format="rgb24") for f in container.decode(video=0)]
    assert len(decoded) == 5 and decoded[0].shape[0] % 2 == 0 and decoded[0].shape[1] % 2 == 0
    assert decoded[0].std() > 10


def test_several_cameras_in_one_run_each_from_its_own_file(tmp_path):
    cams = {"front": DASHCAM, "wide": Camera(200.0, 200.0, 199.5, 99.5, 400, 200, camera_height=1.6)}
    inputs = []
    for k, (name, camera) in enumerate(cams.items()):
        folder = tmp_path / name
        folder.mkdir()
        world = SynthWorld(seed=306 + k, camera_height=camera.camera_height, mount_pitch_deg=camera.pitch_deg)
        for i in range(2):
            Image.fromarray(world.render(i, camera.size, camera.K, lidar=False).rgb).save(
                folder / f"{name}{i}.png"
            )
        if name == "front":
            write_camera_file(folder / "camera.yaml", camera)
        else:  # a nuScenes calibrated_sensor record as it is: K, and a level mount 1.6 m up
            record = {"token": "c0", "sensor_token": "s0", "translation": [1.70, 0.02, 1.6],
                      "rotation": [0.5, -0.5, 0.5, -0.5], "camera_intrinsic": camera.K.tolist()}  # fmt: skip
            (folder / "camera.json").write_text(json.dumps(record))
        inputs.append(folder)
    out = tmp_path / "out"
    proc = _run(*inputs, "--depth-model", SHIPPED, "-o", out)
    assert proc.returncode == 0, proc.stderr
    rows = _rows(out)
    assert [r["camera"].split(os.sep)[-2] for r in rows] == ["front", "front", "wide", "wide"]
    assert [os.path.basename(r["camera"]) for r in rows] == ["camera.yaml"] * 2 + ["camera.json"] * 2
    for r in rows:
        if r["ok"] == "True":
            camera = cams[r["camera"].split(os.sep)[-2]]
            assert np.load(out / "depth" / f"{r['frame']}.npy").shape == camera.size
            # The scale puts the road plane at the file's height (the record's translation z).
            assert abs(float(r["scale"]) * float(r["offset"]) - camera.camera_height) < 1e-3
    assert any(r["ok"] == "True" for r in rows[2:])  # the record's camera calibrated


@requires_shared
def test_every_camera_file_format_gives_the_same_result_on_real_frames(tmp_path):
    import cv2

    kitti = read_camera_file(KITTI_RAW / "2011_09_26" / "calib_cam_to_cam.txt")
    files = {"kitti": KITTI_RAW / "2011_09_26" / "calib_cam_to_cam.txt"}
    write_camera_file(tmp_path / "roadscale.yaml", kitti)
    files["roadscale"] = tmp_path / "roadscale.yaml"
    for suffix in (".yaml", ".xml"):
        path = tmp_path / f"opencv{suffix}"
        fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
        fs.write("image_width", kitti.width)
        fs.write("image_height", kitti.height)
        fs.write("camera_matrix", kitti.K)
        fs.write("distortion_coefficients", np.zeros((1, 5)))
        fs.release()
        files[f"opencv{suffix}"] = path
    ros = tmp_path / "ros.yaml"
    ros.write_text(f"image_width: {kitti.width}\nimage_height: {kitti.height}\ncamera_matrix:\n  rows: 3\n"
                   f"  cols: 3\n  data: {kitti.K.ravel().tolist()}\ndistortion_model: plumb_bob\n"
                   "distortion_coefficients:\n  rows: 1\n  cols: 5\n  data: [0, 0, 0, 0, 0]\n")  # fmt: skip
    files["ros"] = ros
    # One run, a folder of the same two frames per format, each with its file as its camera
    # (camera.yaml / camera.xml beside the images); the KITTI file is the run's --calib, for the
    # folder with none.
    import shutil

    images = [DRIVE23 / "image_02" / "data" / f"000000000{i}.png" for i in (0, 3)]
    folders = []
    for name, path in files.items():
        folder = tmp_path / f"frames_{name}"
        folder.mkdir()
        for image in images:
            shutil.copy(image, folder / image.name)
        if name != "kitti":
            shutil.copy(path, folder / f"camera{'.xml' if path.suffix == '.xml' else '.yaml'}")
        folders.append(folder)
    proc = _run(*folders, "--depth-model", RTMONO, "--calib", files["kitti"], "-o", tmp_path / "out")
    assert proc.returncode == 0, proc.stderr
    rows = _rows(tmp_path / "out")
    scales = {name: [float(r["scale"]) for r in rows if f"frames_{name}{os.sep}" in r["image"]]
              for name in files}  # fmt: skip
    assert all(len(v) == 2 for v in scales.values()), scales
    assert rows[0]["camera"].endswith("calib_cam_to_cam.txt") and rows[-1]["camera"].endswith("camera.yaml")
    assert all(v == scales["kitti"] for v in scales.values()), scales  # every format, one camera
    assert all(13.5 < s < 17.5 for s in scales["kitti"])  # the LiDAR's per-frame ratio is 15.2-16.3


@requires_shared
def test_a_fisheye_camera_is_undistorted_before_the_network_on_real_frames(tmp_path):
    """Real KITTI frames as an equidistant fisheye with K's focal length would see them, and the
    fisheye camera file: the scales match the rectified frames' (what undistortion is for)."""
    import cv2

    kitti = read_camera_file(KITTI_RAW / "2011_09_26" / "calib_cam_to_cam.txt")
    fisheye = replace(kitti, distortion=(0.0, 0.0, 0.0, 0.0), fisheye=True)  # the equidistant lens
    v, u = np.mgrid[0 : kitti.height, 0 : kitti.width]
    pixels = np.stack([u.ravel(), v.ravel()], -1).astype(np.float64)[:, None]
    seen = cv2.fisheye.undistortPoints(pixels, kitti.K, np.zeros(4), P=kitti.K)[:, 0]
    maps = [seen[:, i].reshape(kitti.size).astype(np.float32) for i in (0, 1)]
    # One run of three folders: the rectified frames, the fisheye frames with the fisheye's file,
    # and the fisheye frames taken for a pinhole (the rectified camera's file).
    cameras = {"pinhole": kitti, "fisheye": fisheye, "plain": kitti}
    for folder, camera in cameras.items():
        (tmp_path / folder).mkdir()
        write_camera_file(tmp_path / folder / "camera.yaml", camera)
    for i in (0, 3):
        name = f"000000000{i}.png"
        rgb = read_rgb(DRIVE23 / "image_02" / "data" / name)
        Image.fromarray(rgb).save(tmp_path / "pinhole" / name)
        for folder in ("fisheye", "plain"):
            Image.fromarray(cv2.remap(rgb, *maps, cv2.INTER_LINEAR)).save(tmp_path / folder / name)
    proc = _run(*(tmp_path / f for f in cameras), "--depth-model", RTMONO, "-o", tmp_path / "out")
    assert proc.returncode == 0, proc.stderr
    rows = _rows(tmp_path / "out")
    by_folder = {f: [r for r in rows if f"{os.sep}{f}{os.sep}" in r["image"]] for f in cameras}
    pinhole, undistorted, plain = by_folder.values()
    assert [len(v) for v in by_folder.values()] == [2, 2, 2]
    for a, b in zip(pinhole, undistorted, strict=True):
        assert abs(float(b["scale"]) / float(a["scale"]) - 1) < 0.03, (a["scale"], b["scale"])

    def depth_error(truth_row, row) -> float:
        # The fisheye frames taken for a pinhole: the road near the car barely moves (the scales
        # agree to 2%) but every pixel's depth is in the wrong place. Undistorted, it is in the right one.
        truth, depth = (np.load(tmp_path / "out" / "depth" / f"{r['frame']}.npy") for r in (truth_row, row))
        both = np.isfinite(truth) & np.isfinite(depth)
        return float(np.median(np.abs(depth[both] / truth[both] - 1)))

    for truth_row, row, ignored_row in zip(pinhole, undistorted, plain, strict=True):
        undone, ignored = depth_error(truth_row, row), depth_error(truth_row, ignored_row)
        assert undone < 0.04 and ignored > 3 * undone, (undone, ignored)


@requires_shared
def test_an_official_release_is_fetched_checked_cached_and_used(tmp_path):
    from roadscale.networks.downloads import resolve_depth_model
    from roadscale.networks.weights import DEPTH_RELEASES, KnownWeights

    archive = tmp_path / "mono_640x192.zip"
    with zipfile.ZipFile(archive, "w") as zf:  # the release's layout: the checkpoint files
        for name in ("encoder.pth", "depth.pth"):
            zf.write(RTMONO / name, f"mono_640x192/{name}")
    md5 = hashlib.md5(archive.read_bytes()).hexdigest()
    known = KnownWeights("mono_640x192.zip", archive.as_uri(), md5=md5, licence="test licence")
    said = []
    cache = tmp_path / "cache"
    # A wrong digest is refused and nothing is cached.
    bad = KnownWeights("mono_640x192.zip", archive.as_uri(), md5="0" * 32)
    with pytest.raises(Exception, match="MD5"):
        resolve_depth_model("mono_640x192", cache=cache, known=bad)
    assert not (cache / "depth" / "mono_640x192").exists()
    folder = resolve_depth_model("mono_640x192", cache=cache, known=known, say=said.append)
    assert said and "test licence" in said[0]
    assert (folder / "encoder.pth").read_bytes() == (RTMONO / "encoder.pth").read_bytes()
    assert resolve_depth_model("mono_640x192", cache=cache, known=known, say=said.append) == folder
    assert len(said) == 1  # the licence is printed once, at the download
    assert DEPTH_RELEASES["mono_640x192"].md5 == "a964b8356e08a02d009609d9e3928f7c"
    # The command line finds the cached release by name.
    env = {**os.environ, "ROADSCALE_CACHE": str(cache)}
    proc = _run(DRIVE23, "--depth-model", "mono_640x192", "-o", tmp_path / "out", env=env)
    assert proc.returncode == 0, proc.stderr
    assert json.loads((tmp_path / "out" / "manifest.json").read_text())["settings"]["depth_model"].startswith(
        "mono_640x192@a964b8356e08a02d"
    )


def _zero_frame_video(path: Path) -> None:
    container = av.open(str(path), "w", format="mp4")
    stream = container.add_stream("libx264", rate=10)
    stream.width, stream.height, stream.pix_fmt = 64, 48, "yuv420p"
    container.start_encoding()  # the header, then no frame
    container.close()


def _size_changing_video(path: Path) -> None:
    data = b""
    for k, (w, h) in enumerate(((64, 48), (96, 64))):
        part = path.with_name(f"part{k}.ts")
        container = av.open(str(part), "w", format="mpegts")
        stream = container.add_stream("libx264", rate=10)
        stream.width, stream.height, stream.pix_fmt = w, h, "yuv420p"
        for i in range(3):
            frame = av.VideoFrame.from_ndarray(np.full((h, w, 3), 40 * i, np.uint8), format="rgb24")
            container.mux(stream.encode(frame))
        container.mux(stream.encode())
        container.close()
        data += part.read_bytes()
        part.unlink()
    path.write_bytes(data)  # MPEG-TS segments concatenate into one stream


def test_bad_videos_and_cameras_get_one_line_and_nothing_written(tmp_path, drive_video):
    cam = ["--camera", drive_video.with_suffix(".yaml")]
    garbage = tmp_path / "garbage.mp4"
    garbage.write_bytes(b"\x00not a video" * 100)
    empty = tmp_path / "empty.mp4"
    _zero_frame_video(empty)
    changing = tmp_path / "changing.ts"
    _size_changing_video(changing)
    (tmp_path / "changing.yaml").write_text("width: 64\nheight: 48\nfx: 60\nfy: 60\ncx: 32\ncy: 24\n")
    cases = [
        ([garbage, *cam], "garbage.mp4: not a readable video", False),
        ([empty, *cam], "empty.mp4: the video has no frames", False),
        # one frame a batch: frames 0-2 are finished before frame 3 is read
        ([changing, "--batch-size", "1"], "changing.ts: frame 3 is 96x64 but the video started 64x48", True),
    ]
    missing = tmp_path / "missing.yaml"
    missing.write_text("width: 480\nheight: 270\nfx: 300\ncx: 240\ncy: 135\n")
    cases.append(
        ([drive_video, "--camera", missing, "--depth-model", SHIPPED], "missing.yaml: missing fy", False)
    )
    mm = tmp_path / "mm.yaml"
    mm.write_text("width: 480\nheight: 270\nfx: 4.2\nfy: 4.2\ncx: 240\ncy: 135\n")
    cases.append(([tmp_path / "frame.png", "--camera", mm], "mm.yaml: fx=4.2 cannot be in pixels", False))
    Image.fromarray(np.zeros((300, 400, 3), dtype=np.uint8)).save(tmp_path / "frame.png")
    cases.append(([tmp_path / "frame.png", *cam], "frame.png: the image is 400x300 but its camera", False))
    for k, (args, fragment, written) in enumerate(cases):
        out = tmp_path / f"out{k}"
        extra = [] if "--depth-model" in map(str, args) else ["--depth-model", SHIPPED]
        proc = _run(*args, *extra, "-o", out, "--video-out", tmp_path / f"v{k}.mp4")
        _one_line_error(proc, fragment, out, written)
        assert not (tmp_path / f"v{k}.mp4").exists()


def _cut_off_video(source: Path, path: Path, keep: float) -> None:
    """``source`` re-encoded with its index first (a recorder's faststart), then only the first
    ``keep`` of its bytes: what a power loss leaves of a dashcam file."""
    whole = path.with_name("whole.mp4")
    with (
        av.open(str(source)) as reader,
        av.open(str(whole), "w", options={"movflags": "faststart"}) as writer,
    ):
        stream = writer.add_stream("libx264", rate=10)
        stream.width, stream.height, stream.pix_fmt = DASHCAM.width, DASHCAM.height, "yuv420p"
        for frame in reader.decode(video=0):
            rgb = frame.to_ndarray(format="rgb24")
            writer.mux(stream.encode(av.VideoFrame.from_ndarray(rgb, format="rgb24")))
        writer.mux(stream.encode())
    data = whole.read_bytes()
    path.write_bytes(data[: int(len(data) * keep)])
    whole.unlink()


def test_a_cut_off_video_is_an_error_naming_where_it_ends_and_end_takes_what_is_left(drive_video, tmp_path):
    """Its header says 12 frames (1.2 s); the threaded decoder stops quietly where the bytes end. The
    end is checked before the first frame (a seek near it), so nothing is written."""
    cut = tmp_path / "cut.mp4"
    _cut_off_video(drive_video, cut, keep=0.6)
    out = tmp_path / "out"
    proc = _run(cut, "--camera", drive_video.with_suffix(".yaml"), "--depth-model", SHIPPED, "-o", out,
                "--batch-size", "1")  # fmt: skip
    found = re.search(r"cut off: it decodes to ([\d.]+) s of the 1.2 s .* with --end ([\d.]+)", proc.stderr)
    assert found, proc.stderr
    decoded_s, end = float(found.group(1)), found.group(2)
    assert 0 < decoded_s < 1.2
    _one_line_error(proc, "cut.mp4: the video is cut off", out, written=False)
    # The remedy the message gives: --end takes the readable part as a whole run, every frame of it.
    proc = _run(cut, "--camera", drive_video.with_suffix(".yaml"), "--depth-model", SHIPPED, "-o",
                tmp_path / "taken", "--end", end)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert len(_rows(tmp_path / "taken")) == round(float(end) * 10)  # 10 frames/s


def test_a_start_past_the_end_of_a_video_is_refused_before_anything_is_written(drive_video, tmp_path):
    out = tmp_path / "out"
    proc = _run(drive_video, "--depth-model", SHIPPED, "-o", out, "--start", "60")
    _one_line_error(proc, "past the video's end", out)


@pytest.mark.parametrize("rotation, band", [(-90, "right"), (90, "left"), (180, "bottom"), (0, "top")])
def test_a_phone_video_is_read_upright_as_its_display_matrix_says(tmp_path, rotation, band):
    """A phone stores its frames as the sensor sees them and a display matrix to turn them by (an
    upright phone: -90, ffprobe's "rotation of -90.00 degrees"; upside down in a mount: 180)."""
    from roadscale.io.video import iter_video_frames, probe_video

    path = tmp_path / "phone.mp4"
    container = av.open(str(path), "w")
    stream = container.add_stream("libx264", rate=10)
    stream.width, stream.height, stream.pix_fmt = 64, 48, "yuv420p"
    stream.set_display_rotation(rotation)
    stored = np.zeros((48, 64, 3), np.uint8)
    stored[:8] = 255  # a white band along the stored frame's top
    for _ in range(2):
        container.mux(stream.encode(av.VideoFrame.from_ndarray(stored, format="rgb24")))
    container.mux(stream.encode())
    container.close()
    turned = rotation % 180 != 0
    info = probe_video(path)
    assert (info.height, info.width) == ((64, 48) if turned else (48, 64))
    frames = [image for *_, image in iter_video_frames(path)]
    assert len(frames) == 2 and all(f.shape == (info.height, info.width, 3) for f in frames)
    shown = frames[0]
    edges = {"top": shown[:6], "bottom": shown[-6:], "left": shown[:, :6], "right": shown[:, -6:]}
    assert {name for name, pixels in edges.items() if pixels.mean() > 200} == {band}
