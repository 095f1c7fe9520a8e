"""The bad-input corpus, second part: videos, camera files, speed files, calibrate-height, run
folders, backends, Ray and every verb's outputs, as a new user gets them wrong.

Each row is (id, command, exit code, fragment of the one-line message, paths that must not
exist afterwards). Every case runs the real command line (``roadscale.cli.main`` in this process)
and asserts the exit code, one line on stderr starting with ``error:`` that holds the fragment
(no traceback, no internal error), that nothing in the workspace changed (every file's SHA-256),
and that none of the row's output paths was written, not even half. ``@name`` stands for a file
of the workspace; ``@new/...`` for a path under a fresh folder of the case's own.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from helpers import assert_one_line_refusal, tree_digests
from PIL import Image

from roadscale.camera import Camera, write_camera_file
from roadscale.cli import main
from roadscale.io.video import write_mp4

#: The frames' camera (96x320, a KITTI-like lens).
CAMERA = Camera(200.0, 200.0, 159.5, 47.5, 320, 96, camera_height=1.6)
CAM = ["--camera", "@cam_yaml"]
SHIPPED = ["--depth-model", "shipped"]


def _frames(count: int, size=(96, 320)) -> list[np.ndarray]:
    from roadscale.synth import SynthWorld

    world = SynthWorld(seed=320, camera_height=CAMERA.camera_height)
    camera = CAMERA if size == (96, 320) else CAMERA.resized(size)
    return [world.render(i, camera.size, camera.K, lidar=False).rgb for i in range(count)]


def _video(path: Path, frames, fmt: str, codec: str, fps: int = 10) -> None:
    import av

    container = av.open(str(path), "w", format=fmt)
    stream = container.add_stream(codec, rate=fps)
    stream.height, stream.width = frames[0].shape[:2]
    stream.pix_fmt = "yuv420p"
    for rgb in frames:
        container.mux(stream.encode(av.VideoFrame.from_ndarray(np.ascontiguousarray(rgb), format="rgb24")))
    container.mux(stream.encode())
    container.close()


def _cut(path: Path, source: Path, fraction: float) -> None:
    data = source.read_bytes()
    path.write_bytes(data[: int(len(data) * fraction)])


def _audio_only(path: Path) -> None:
    import av

    container = av.open(str(path), "w", format="mp4")
    stream = container.add_stream("aac", rate=16000)
    frame = av.AudioFrame.from_ndarray(np.zeros((1, 1024), np.float32), format="fltp", layout="mono")
    frame.sample_rate = 16000
    for _ in range(10):
        container.mux(stream.encode(frame))
    container.mux(stream.encode())
    container.close()


def _yaml(fields: dict) -> str:
    return "".join(f"{k}: {v}\n" for k, v in fields.items())


GOOD = {"width": 320, "height": 96, "fx": 200.0, "fy": 200.0, "cx": 159.5, "cy": 47.5}

#: Camera files, by name: their text.
CAMERA_FILES = {
    "cam_typo.yaml": _yaml({**{k: v for k, v in GOOD.items() if k != "fx"}, "fxx": 200}),
    "cam_deep.yaml": "width: " + "[" * 4000 + "]" * 4000 + "\n",
    "cam_deep_map.yaml": "{a: " * 3000 + "1" + "}" * 3000 + "\n",
    "cam_bigint.yaml": _yaml({**GOOD, "fx": "9" * 401}),
    "cam_hugeint.yaml": _yaml({**GOOD, "fx": "9" * 5000}),
    "cam_bigheight.yaml": _yaml({**GOOD, "camera_height": "9" * 401}),
    "cam_bigbonnet.yaml": _yaml({**GOOD, "bonnet_row": "9" * 401}),
    "cam_bigwidth.yaml": _yaml({**GOOD, "width": "9" * 401}),
    "cam_1e308.yaml": _yaml({**GOOD, "pitch_deg": "1e308"}),
    "cam_nan.yaml": _yaml({**GOOD, "fy": ".nan"}),
    "cam_inf.yaml": _yaml({**GOOD, "cx": ".inf"}),
    "cam_negf.yaml": _yaml({**GOOD, "fx": -200}),
    "cam_zerof.yaml": _yaml({**GOOD, "fy": 0}),
    "cam_text.yaml": _yaml({**GOOD, "fx": "wide"}),
    "cam_bool.yaml": _yaml({**GOOD, "fx": "true"}),
    "cam_list_f.yaml": _yaml({**GOOD, "fx": "[200, 200]"}),
    "cam_pp_out.yaml": _yaml({**GOOD, "cx": 900}),
    "cam_height0.yaml": _yaml({**GOOD, "camera_height": 0}),
    "cam_height_neg.yaml": _yaml({**GOOD, "camera_height": -1.5}),
    "cam_height_far.yaml": _yaml({**GOOD, "camera_height": 500}),
    "cam_pitch_far.yaml": _yaml({**GOOD, "pitch_deg": 120}),
    "cam_roll_far.yaml": _yaml({**GOOD, "roll_deg": -100}),
    "cam_dist_short.yaml": _yaml({**GOOD, "distortion": "[0.1, 0.2, 0.3]"}),
    "cam_dist_text.yaml": _yaml({**GOOD, "distortion": "[a, b, c, d, e]"}),
    "cam_fisheye_text.yaml": _yaml({**GOOD, "fisheye": "maybe"}),
    "cam_bonnet_above.yaml": _yaml({**GOOD, "bonnet_row": 10}),
    "cam_bonnet_text.yaml": _yaml({**GOOD, "bonnet_row": "low"}),
    "cam_unknown.yaml": _yaml({**GOOD, "colour": "red"}),
    "cam_duplicate.yaml": _yaml(GOOD) + "fx: 300\n",
    "cam_empty.yaml": "",
    "cam_list.yaml": "- 1\n- 2\n",
    "cam_invalid.yaml": "width: [320\nheight: 96\n",
    "cam_tabs.yaml": "width:\t320\n\theight: 96\n",
    "cam_nus_list.json": json.dumps([{"camera_intrinsic": [[200, 0, 159.5], [0, 200, 47.5], [0, 0, 1]]}]),
    "cam_nus_bigint.json": '{"camera_intrinsic": [[200, 0, 159.5], [0, 200, 47.5], [0, 0, 1]], '
    '"translation": [1.7, 0.0, ' + "9" * 401 + '], "rotation": [0.5, -0.5, 0.5, -0.5]}',
    "cam_nus_quat.json": json.dumps({"camera_intrinsic": [[200, 0, 159.5], [0, 200, 47.5], [0, 0, 1]],
                                     "translation": [1.7, 0.0, 1.5], "rotation": [3, 0, 0, 0]}),
    "cam_ros_zero.yaml": "image_width: 320\nimage_height: 96\ncamera_matrix:\n  rows: 3\n  cols: 3\n"
    "  data: [0, 0, 0, 0, 0, 0, 0, 0, 0]\n",
    "cam_ros_bigint.yaml": "image_width: 320\nimage_height: 96\ncamera_matrix:\n  rows: 3\n  cols: 3\n"
    "  data: [" + "9" * 401 + ", 0, 159.5, 0, 200, 47.5, 0, 0, 1]\n",
    "cam_ros_eight.yaml": "image_width: 320\nimage_height: 96\ncamera_matrix:\n  rows: 3\n  cols: 3\n"
    "  data: [200, 0, 159.5, 0, 200, 47.5, 0, 0]\n",
    "cam_opencv_inf.yml": "%YAML:1.0\n---\nimage_width: 320\nimage_height: 96\ncamera_matrix: !!opencv-matrix\n"
    "   rows: 3\n   cols: 3\n   dt: d\n   data: [ 1e400, 0., 159.5, 0., 200., 47.5, 0., 0., 1. ]\n",
    "cam_kitti_short.txt": "P2: 1 2 3 4 5\n",
    "cam_kitti_big.txt": "P2: " + " ".join(["9" * 401] * 12) + "\n",
}  # fmt: skip

#: Speed files, by name: their text.
SPEED_FILES = {
    "speed_back.csv": "time,speed\n0,10\n1,10\n0.5,10\n",
    "speed_one.csv": "time,speed\n0,10\n",
    "speed_neg.csv": "time,speed\n0,-5\n1,10\n",
    "speed_nan.csv": "time,speed\n0,nan\n1,10\n",
    "speed_bigint.csv": "time,speed\n0," + "9" * 401 + "\n1,10\n",
    "speed_text.csv": "time,speed\n0,fast\n1,10\n",
    "speed_no_header.csv": "0,10\n1,10\n",
    "speed_empty.csv": "",
    "speed_short.csv": "time,speed\n0,10\n0.2,10\n",
    "speed_ok.csv": "time,speed\n0,10\n10,10\n",
}


@pytest.fixture(scope="module")
def ws(tmp_path_factory):
    """A workspace of good and bad files; a case may only ever read it."""
    root = tmp_path_factory.mktemp("surfaces")
    f: dict[str, Path] = {"root": root}
    frames = _frames(8)
    for k, rgb in enumerate(frames[:3]):
        (root / "frames").mkdir(exist_ok=True)
        Image.fromarray(rgb).save(root / "frames" / f"{k:010d}.png")
    Image.fromarray(frames[0]).save(root / "frame.png")
    named = root / "named"
    named.mkdir()
    for k, rgb in enumerate(frames[:3]):
        Image.fromarray(rgb).save(named / f"shot_{chr(97 + k)}.png")
    (root / "image_02").mkdir()  # a KITTI drive whose frames are not numbered
    (root / "drive" / "image_02" / "data").mkdir(parents=True)
    for k, rgb in enumerate(frames[:3]):
        Image.fromarray(rgb).save(root / "drive" / "image_02" / "data" / f"frame_{k}.png")
    (root / "drive" / "image_02" / "timestamps.txt").write_text(
        "".join(f"2011-09-26 13:02:{25 + k:02d}.000000000\n" for k in range(3))
    )
    write_camera_file(root / "cam.yaml", CAMERA)
    write_mp4(root / "drive.mp4", frames, fps=10.0, crf=18)
    _video(root / "drive.mkv", frames * 3, "matroska", "libx264")
    _video(root / "drive.webm", frames * 3, "webm", "libvpx-vp9")
    _video(root / "drive.avi", frames * 3, "avi", "mpeg4")
    _cut(root / "cut_half.mkv", root / "drive.mkv", 0.5)
    _cut(root / "cut_half.webm", root / "drive.webm", 0.5)
    _cut(root / "cut_half.mp4", root / "drive.mp4", 0.5)  # an MP4's index is at its end
    _cut(root / "cut_head.mkv", root / "drive.mkv", 0.02)
    _video(root / "tiny_32x10.mp4", [np.zeros((10, 32, 3), np.uint8) + 128] * 4, "mp4", "libx264")
    _video(root / "small_52x16.mp4", _frames(4, (16, 52)), "mp4", "libx264")
    _audio_only(root / "audio_only.mp4")
    (root / "empty.mp4").write_bytes(b"")
    (root / "text.mp4").write_text("not a video")
    (root / "folder.mp4").mkdir()
    for name, text in {**CAMERA_FILES, **SPEED_FILES}.items():
        (root / name).write_text(text)
    (root / "cam_binary.yaml").write_bytes(bytes(range(256)) * 4)
    # Output folders that are not runs, or another command's: their files must stay as they are.
    user = root / "user_folder"
    (user / "depth").mkdir(parents=True)
    (user / "depth" / "thesis.npy").write_bytes(b"the user's own work")
    (user / "notes.txt").write_text("mine")
    (user / ".draft.tmp").write_text("the user's own temporary file")
    other = root / "other_run"
    other.mkdir()
    (other / "manifest.json").write_text(json.dumps({"roadscale_run": 1, "command": "train", "settings": {}}))
    (other / "calibration.csv").write_text("frame\n")
    damaged = root / "damaged_run"
    damaged.mkdir()
    (damaged / "manifest.json").write_text('{"roadscale_run": 1, "comm')
    (damaged / "calibration.csv").write_text("frame\n")
    listed = root / "list_manifest"
    listed.mkdir()
    (listed / "manifest.json").write_text("[1, 2, 3]")
    inside = root / "run_with_input" / "depth"
    inside.mkdir(parents=True)
    Image.fromarray(frames[0]).save(inside / "input.png")
    (root / "run_with_input" / "manifest.json").write_text(
        json.dumps({"roadscale_run": 1, "command": "predict", "settings": {}, "outputs": ["depth"]})
    )
    (root / "a_file").write_text("I am a file")
    f.update({p.name.replace(".", "_"): p for p in root.iterdir()})
    f["in_depth"] = inside / "input.png"
    f["kitti_drive"] = root / "drive"
    return f


def _expand(ws, new: Path, item: str) -> str:
    if item.startswith("@new/"):
        return str(new / item[5:])
    if item.startswith("@"):
        key, _, rest = item[1:].partition("/")
        base = ws[key] if key in ws else ws["root"] / key
        return str(base / rest) if rest else str(base)
    return item


def _predict(source: str, *rest: str) -> list[str]:
    return ["predict", source, *SHIPPED, *rest]


# (id, argv, exit code, fragment of the one error line, outputs that must not exist afterwards)
CASES = [
    # videos: checked like images, cut files found from every count and duration
    ("video-mkv-cut-half", _predict("@cut_half_mkv", *CAM, "-o", "@new/o"), 2, "--end", ["@new/o"]),
    ("video-webm-cut-half", _predict("@cut_half_webm", *CAM, "-o", "@new/o"), 2, "--end", ["@new/o"]),
    ("video-mp4-cut-half", _predict("@cut_half_mp4", *CAM, "-o", "@new/o"), 2, "cut_half.mp4", ["@new/o"]),
    ("video-mkv-cut-head", _predict("@cut_head_mkv", *CAM, "-o", "@new/o"), 2, "cut_head.mkv", ["@new/o"]),
    ("video-tiny-32x10", _predict("@tiny_32x10_mp4", "-o", "@new/o"), 2, "32x10", ["@new/o"]),
    ("video-small-52x16", _predict("@small_52x16_mp4", "-o", "@new/o"), 2, "52x16", ["@new/o"]),
    ("video-audio-only", _predict("@audio_only_mp4", *CAM, "-o", "@new/o"), 2, "no video stream", ["@new/o"]),
    ("video-empty", _predict("@empty_mp4", *CAM, "-o", "@new/o"), 2, "empty.mp4", ["@new/o"]),
    ("video-text", _predict("@text_mp4", *CAM, "-o", "@new/o"), 2, "text.mp4", ["@new/o"]),
    ("video-folder-named-mp4", _predict("@folder_mp4", *CAM, "-o", "@new/o"), 2, "folder.mp4", ["@new/o"]),
    ("video-start-past-end", _predict("@drive_mp4", *CAM, "--start", "100", "-o", "@new/o"), 2, "--start",
     ["@new/o"]),
    ("video-end-before-start", _predict("@drive_mp4", *CAM, "--start", "0.5", "--end", "0.2", "-o", "@new/o"),
     2, "--end", ["@new/o"]),
    ("video-every-zero", _predict("@drive_mp4", *CAM, "--every", "0", "-o", "@new/o"), 2, "--every",
     ["@new/o"]),
    ("video-every-negative", _predict("@drive_mp4", *CAM, "--every", "-2", "-o", "@new/o"), 2, "--every",
     ["@new/o"]),
    ("video-start-nan", _predict("@drive_mp4", *CAM, "--start", "nan", "-o", "@new/o"), 2, "--start",
     ["@new/o"]),
    ("video-end-inf", _predict("@drive_mp4", *CAM, "--end", "-inf", "-o", "@new/o"), 2, "--end", ["@new/o"]),
    ("video-camera-other-size", _predict("@drive_avi", "--camera", "@cam_pp_out_yaml", "-o", "@new/o"), 2,
     "principal point", ["@new/o"]),
    # --video-out: checked before the first frame
    ("video-out-is-input", _predict("@drive_mp4", *CAM, "--video-out", "@drive_mp4", "-o", "@new/o"), 2,
     "input", ["@new/o"]),
    ("video-out-folder", _predict("@drive_mp4", *CAM, "--video-out", "@frames", "-o", "@new/o"), 2,
     "folder", ["@new/o"]),
    ("video-out-suffix", _predict("@drive_mp4", *CAM, "--video-out", "@new/depth.avi", "-o", "@new/o"), 2,
     ".mp4", ["@new/o", "@new/depth.avi"]),
    ("video-out-under-file", _predict("@drive_mp4", *CAM, "--video-out", "@a_file/x.mp4", "-o", "@new/o"), 2,
     "a_file", ["@new/o"]),
]  # fmt: skip

# camera files: every one a single line naming the file, exit 2, nothing written
_CAMERA_FRAGMENTS = {
    "cam_typo.yaml": "fxx", "cam_deep.yaml": "nested too deeply", "cam_deep_map.yaml": "nested too deeply",
    "cam_bigint.yaml": "fx", "cam_hugeint.yaml": "cam_hugeint.yaml", "cam_bigheight.yaml": "camera_height",
    "cam_bigbonnet.yaml": "bonnet_row", "cam_bigwidth.yaml": "width", "cam_1e308.yaml": "pitch_deg",
    "cam_nan.yaml": "fy", "cam_inf.yaml": "cx", "cam_negf.yaml": "cam_negf.yaml",
    "cam_zerof.yaml": "cam_zerof.yaml", "cam_text.yaml": "fx", "cam_bool.yaml": "fx", "cam_list_f.yaml": "fx",
    "cam_pp_out.yaml": "principal point", "cam_height0.yaml": "height", "cam_height_neg.yaml": "height",
    "cam_height_far.yaml": "height", "cam_pitch_far.yaml": "pitch", "cam_roll_far.yaml": "roll",
    "cam_dist_short.yaml": "distortion", "cam_dist_text.yaml": "distortion", "cam_fisheye_text.yaml": "fisheye",
    "cam_bonnet_above.yaml": "bonnet", "cam_bonnet_text.yaml": "bonnet_row", "cam_unknown.yaml": "colour",
    "cam_duplicate.yaml": "twice", "cam_empty.yaml": "cam_empty.yaml", "cam_list.yaml": "mapping",
    "cam_invalid.yaml": "YAML", "cam_tabs.yaml": "cam_tabs.yaml", "cam_nus_list.json": "calibrated_sensor",
    "cam_nus_bigint.json": "translation", "cam_nus_quat.json": "quaternion", "cam_ros_zero.yaml": "all zeros",
    "cam_ros_bigint.yaml": "camera_matrix", "cam_ros_eight.yaml": "9 numbers", "cam_opencv_inf.yml": "fx",
    "cam_kitti_short.txt": "cam_kitti_short.txt", "cam_kitti_big.txt": "P2",
    "cam_binary.yaml": "not a text file",
}  # fmt: skip
for _name, _fragment in _CAMERA_FRAGMENTS.items():
    _key = _name.replace(".", "_")
    CASES.append((f"camera-{_name}", _predict("@frame_png", "--camera", f"@{_key}", "-o", "@new/o"), 2,
                  _fragment, ["@new/o"]))  # fmt: skip
CASES.append(("camera-on-video", _predict("@drive_mp4", "--camera", "@cam_deep_yaml", "-o", "@new/o"), 2,
              "nested too deeply", ["@new/o"]))  # fmt: skip

_HEIGHT = ["calibrate-height", "@drive_mp4", *SHIPPED, *CAM]
CASES += [
    # calibrate-height: outputs, speed files, options
    ("height-out-is-camera", [*_HEIGHT, "--speed", "@speed_ok_csv", "-o", "@cam_yaml"], 2, "input", []),
    ("height-out-is-speed", [*_HEIGHT, "--speed", "@speed_ok_csv", "-o", "@speed_ok_csv"], 2, ".yaml", []),
    ("height-out-folder", [*_HEIGHT, "--speed", "@speed_ok_csv", "-o", "@frames"], 2, "folder", []),
    ("height-out-suffix", [*_HEIGHT, "--speed", "@speed_ok_csv", "-o", "@new/cam.txt"], 2, ".yaml",
     ["@new/cam.txt"]),
    ("height-out-under-file", [*_HEIGHT, "--speed", "@speed_ok_csv", "-o", "@a_file/c.yaml"], 2, "a_file", []),
    ("height-unnumbered-kitti", ["calibrate-height", "@kitti_drive", *SHIPPED, *CAM, "--speed", "@speed_ok_csv",
                                 "-o", "@new/c.yaml"], 2, "frame number", ["@new/c.yaml"]),
    ("height-no-fps", ["calibrate-height", "@named", *SHIPPED, *CAM, "--speed", "@speed_ok_csv"], 2, "--fps", []),
    ("height-fps-zero", ["calibrate-height", "@named", *SHIPPED, *CAM, "--speed", "@speed_ok_csv", "--fps", "0"],
     2, "--fps", []),
    ("height-motion-bogus", [*_HEIGHT, "--speed", "@speed_ok_csv", "--motion", "lidar"], 2, "--motion", []),
    ("height-pnp-and-pose", [*_HEIGHT, "--speed", "@speed_ok_csv", "--motion", "pnp", "--pose-model", "@frames"],
     2, "not both", []),
    ("height-pose-missing", [*_HEIGHT, "--speed", "@speed_ok_csv", "--pose-model", "@new/pose"], 2,
     "--pose-model", []),
    ("height-every-zero", [*_HEIGHT, "--speed", "@speed_ok_csv", "--every", "0"], 2, "--every", []),
    ("height-start-negative", [*_HEIGHT, "--speed", "@speed_ok_csv", "--start", "-1"], 2, "--start", []),
    ("height-start-past-end", [*_HEIGHT, "--speed", "@speed_ok_csv", "--start", "5"], 2, "--start", []),
    ("height-speed-too-short", [*_HEIGHT, "--speed", "@speed_short_csv"], 2, "speed_short.csv", []),
    ("height-two-cameras", [*_HEIGHT, "--speed", "@speed_ok_csv", "--intrinsics", "1,1,1,1"], 2, "one of", []),
    ("height-road-model", [*_HEIGHT, "--speed", "@speed_ok_csv", "--road-source", "lidar"], 2, "--road-source",
     []),
    ("height-missing-input", ["calibrate-height", "@new/none.mp4", *SHIPPED, "--speed", "@speed_ok_csv"], 2,
     "none.mp4", []),
    ("height-cut-video", ["calibrate-height", "@cut_half_mkv", *SHIPPED, *CAM, "--speed", "@speed_ok_csv"], 2,
     "cut_half.mkv", []),
    ("height-tiny-video", ["calibrate-height", "@tiny_32x10_mp4", *SHIPPED, "--speed", "@speed_ok_csv"], 2,
     "32x10", []),
]  # fmt: skip
_SPEED_FRAGMENTS = {
    "speed_back.csv": "increase", "speed_one.csv": "two", "speed_neg.csv": ">= 0", "speed_nan.csv": "finite",
    "speed_bigint.csv": "finite", "speed_text.csv": "numbers", "speed_no_header.csv": "column",
    "speed_empty.csv": "column",
}  # fmt: skip
for _name, _fragment in _SPEED_FRAGMENTS.items():
    _key = _name.replace(".", "_")
    CASES.append((f"height-{_name}", [*_HEIGHT, "--speed", f"@{_key}", "-o", "@new/c.yaml"], 2, _fragment,
                  ["@new/c.yaml"]))  # fmt: skip

CASES += [
    # run folders: only a run's own files are ever replaced
    ("overwrite-not-a-run", _predict("@frame_png", *CAM, "-o", "@user_folder", "--overwrite"), 2,
     "not a roadscale run", []),
    ("resume-not-a-run", _predict("@frame_png", *CAM, "-o", "@user_folder", "--resume"), 2,
     "not a roadscale run", []),
    ("plain-into-user-folder", _predict("@frame_png", *CAM, "-o", "@user_folder"), 2, "--overwrite", []),
    ("overwrite-other-command", _predict("@frame_png", *CAM, "-o", "@other_run", "--overwrite"), 2, "'train'",
     []),
    ("resume-other-command", _predict("@frame_png", *CAM, "-o", "@other_run", "--resume"), 2, "'train'", []),
    ("overwrite-damaged-manifest", _predict("@frame_png", *CAM, "-o", "@damaged_run", "--overwrite"), 2,
     "damaged", []),
    ("overwrite-list-manifest", _predict("@frame_png", *CAM, "-o", "@list_manifest", "--overwrite"), 2,
     "damaged", []),
    ("overwrite-input-inside", _predict("@in_depth", *CAM, "-o", "@run_with_input", "--overwrite"), 2,
     "lies in", []),
    ("out-is-input-folder", _predict("@frames", *CAM, "-o", "@frames", "--overwrite"), 2, "input", []),
    ("out-is-a-file", _predict("@frame_png", *CAM, "-o", "@a_file"), 2, "is a file", []),
    ("out-under-a-file", _predict("@frame_png", *CAM, "-o", "@a_file/out"), 2, "a_file", []),
    ("overwrite-and-resume", _predict("@frame_png", *CAM, "-o", "@new/o", "--overwrite", "--resume"), 2,
     "not both", ["@new/o"]),
    ("ray-into-user-folder", _predict("@frame_png", *CAM, "-o", "@user_folder", "--ray", "local"), 2,
     "--overwrite", []),
    ("ray-overwrite-not-a-run", _predict("@frame_png", *CAM, "-o", "@user_folder", "--ray", "local",
                                         "--overwrite"), 2, "not a roadscale run", []),
    ("ray-into-other-command", _predict("@frame_png", *CAM, "-o", "@other_run", "--ray", "local", "--resume"),
     2, "'train'", []),
    # backends and devices
    ("backend-bogus", _predict("@frame_png", *CAM, "--backend", "tensorrt", "-o", "@new/o"), 2, "--backend",
     ["@new/o"]),
    ("backend-onnx-cuda", _predict("@frame_png", *CAM, "--backend", "onnx", "--device", "cuda", "-o", "@new/o"),
     2, "cuda", ["@new/o"]),
    ("device-bogus", _predict("@frame_png", *CAM, "--device", "tpu", "-o", "@new/o"), 2, "--device",
     ["@new/o"]),
    ("device-cuda-absent", _predict("@frame_png", *CAM, "--device", "cuda", "-o", "@new/o"), 2, "cuda",
     ["@new/o"]),
    ("batch-zero", _predict("@frame_png", *CAM, "--batch-size", "0", "-o", "@new/o"), 2, "--batch-size",
     ["@new/o"]),
    ("outputs-unknown", _predict("@frame_png", *CAM, "--outputs", "depth,ply", "-o", "@new/o"), 2, "--outputs",
     ["@new/o"]),
    ("outputs-empty", _predict("@frame_png", *CAM, "--outputs", ",", "-o", "@new/o"), 2, "--outputs", ["@new/o"]),
    ("interval-floor-one", _predict("@frame_png", *CAM, "--interval-floor", "2", "-o", "@new/o"), 2,
     "--interval-floor", ["@new/o"]),
    ("temporal-bogus", _predict("@frame_png", *CAM, "--temporal", "kalman", "-o", "@new/o"), 2, "--temporal",
     ["@new/o"]),
    ("grid-bogus", _predict("@frame_png", *CAM, "--output-grid", "half", "-o", "@new/o"), 2, "--output-grid",
     ["@new/o"]),
    ("road-source-bogus", _predict("@frame_png", *CAM, "--road-source", "sky", "-o", "@new/o"), 2,
     "--road-source", ["@new/o"]),
    ("road-model-missing", _predict("@frame_png", *CAM, "--road-source", "adas:@new/none.xml", "-o", "@new/o"),
     2, "none.xml", ["@new/o"]),
    ("segformer-not-a-folder", _predict("@frame_png", *CAM, "--road-source", "segformer:@a_file", "-o",
                                        "@new/o"), 2, "a_file", ["@new/o"]),
    ("pitch-option-far", _predict("@frame_png", *CAM, "--pitch", "95", "-o", "@new/o"), 2, "pitch", ["@new/o"]),
    ("roll-option-far", _predict("@frame_png", *CAM, "--roll", "-91", "-o", "@new/o"), 2, "roll", ["@new/o"]),
    ("height-option-far", _predict("@frame_png", *CAM, "--camera-height", "1000", "-o", "@new/o"), 2,
     "height", ["@new/o"]),
    ("bonnet-option-above", _predict("@frame_png", *CAM, "--bonnet-row", "5", "-o", "@new/o"), 2, "bonnet",
     ["@new/o"]),
    ("intrinsics-and-camera", _predict("@frame_png", *CAM, "--intrinsics", "1,1,1,1", "-o", "@new/o"), 2,
     "one of", ["@new/o"]),
    # export-onnx, evaluate, synth, train, demo: outputs against inputs
    ("export-out-folder", ["export-onnx", *SHIPPED, "-o", "@frames"], 2, "folder", []),
    ("export-out-suffix", ["export-onnx", *SHIPPED, "-o", "@new/m.pth"], 2, ".onnx", ["@new/m.pth"]),
    ("export-out-under-file", ["export-onnx", *SHIPPED, "-o", "@a_file/m.onnx"], 2, "a_file", []),
    ("export-missing-model", ["export-onnx", "--depth-model", "@new/none", "-o", "@new/m.onnx"], 2, "none",
     ["@new/m.onnx"]),
    ("evaluate-out-is-root", ["evaluate", "--split", "@speed_ok_csv", "--kitti-root", "@frames", *SHIPPED,
                              "--out", "@frames"], 2, "input", []),
    ("evaluate-out-is-file", ["evaluate", "--split", "@speed_ok_csv", *SHIPPED, "--out", "@a_file"], 2,
     "is a file", []),
    ("synth-out-is-file", ["synth", "--out", "@a_file", "--frames", "2"], 2, "is a file", []),
    ("synth-out-is-camera", ["synth", "--out", "@cam_yaml", "--camera", "@cam_yaml"], 2, "cam.yaml", []),
    ("synth-camera-pitch", ["synth", "--out", "@new/s", "--camera", "@cam_1e308_yaml"], 2, "pitch_deg",
     ["@new/s"]),
    ("train-out-is-file", ["train", "--config", "@speed_ok_csv", "--out", "@a_file"], 2, "is a file", []),
    ("demo-out-is-file", ["demo", "-o", "@a_file"], 2, "is a file", []),
    ("demo-out-is-kitti-root", ["demo", "-o", "@frames", "--kitti-root", "@frames"], 2, "input", []),
]  # fmt: skip


@pytest.mark.parametrize(
    ("argv", "code", "fragment", "absent"), [c[1:] for c in CASES], ids=[c[0] for c in CASES]
)
def test_bad_input_on_every_surface(ws, tmp_path, capfd, argv, code, fragment, absent):
    new = tmp_path / "new"
    new.mkdir()
    before = tree_digests(ws["root"])
    assert main([_expand(ws, new, a) for a in argv]) == code
    assert_one_line_refusal(capfd.readouterr(), fragment)
    assert tree_digests(ws["root"]) == before, "a refused command changed the workspace"
    for path in absent:
        assert not Path(_expand(ws, new, path)).exists(), f"{path} was written by a refused command"


def test_this_corpus_adds_over_a_hundred_cases_with_unique_ids():
    ids = [c[0] for c in CASES]
    assert len(ids) == len(set(ids)) and len(ids) >= 100, len(ids)
