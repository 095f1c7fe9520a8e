"""`roadscale demo`: the report's numbers come from the run, the page renders, the shipped model loads."""

import base64
import csv
import importlib.util
import io
import json
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import KITTI_RAW, MODELS, ROOT, requires_shared
from PIL import Image

from roadscale.demo import kitti_data, run_demo, synthetic_data
from roadscale.metrics import compute_errors
from roadscale.pretrained import load_shipped_depth_model, shipped_model_card, shipped_model_folder

SIZE = (96, 320)
FRAMES = 6


@pytest.fixture(scope="module")
def demo_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("demo")
    data = synthetic_data(out / "data", seed=300, num_frames=FRAMES, size=SIZE, workers=1)
    return run_demo(data, out, log=lambda text: None)


def _cached_values(out: Path) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    values = {}
    for path in sorted((out / "cache").glob("*.npz")):
        with np.load(path) as data:
            values[path.stem] = (data["gt"].astype(np.float64), data["pred"].astype(np.float64))
    return values


def _read_csv(path: Path) -> list[dict]:
    with open(path) as f:
        return list(csv.DictReader(f))


def _row_from_saved(values, per_frame, scale_column) -> tuple[float, int]:
    errors = []
    for frame in per_frame:
        if frame[scale_column] == "":
            continue  # a frame the method could not calibrate: not in its row
        gt, pred = values[frame["name"]]
        scaled = np.clip(pred * float(frame[scale_column]), 1e-3, 80.0)
        errors.append(compute_errors(gt, scaled).abs_rel)
    return float(np.mean(errors)), len(errors)


def test_table_rows_recomputed_from_the_saved_per_frame_results(demo_run):
    out = demo_run.out
    results = json.loads((out / "results.json").read_text())
    per_frame = _read_csv(out / "per_frame.csv")
    assert len(per_frame) == FRAMES
    method = oracle = _cached_values(out)  # one pass: every row is scored on the same pixels
    assert set(method) == {f["name"] for f in per_frame}
    for key, column, values in (
        ("road", "road_scale", method),
        ("oracle", "oracle_scale", oracle),
        ("gt_median", "true_scale", method),
        ("fixed_plane", "fixed_plane_scale", method),
        ("gt_single_test", "single_scale", method),
    ):
        abs_rel, used = _row_from_saved(values, per_frame, column)
        row = results["table1"][key]
        assert row["frames_used"] == used, key
        assert row["abs_rel"] == pytest.approx(abs_rel, rel=1e-6), key
    # The single scale is the median of the per-frame true scales.
    true_scales = [float(f["true_scale"]) for f in per_frame]
    assert float(per_frame[0]["single_scale"]) == pytest.approx(np.median(true_scales))
    # Raw: scale 1, far off (the network's unit is not the metre).
    assert results["table1"]["raw"]["abs_rel"] > 0.5


def test_road_scale_is_the_camera_height_over_the_plane_distance(demo_run):
    # Independent of the evaluation code: refit the first calibrated frame from its depth and labels.
    from roadscale.calibration import RoadCalibrator
    from roadscale.kitti import KittiFrames, read_split_file
    from roadscale.synth import read_road_mask

    out = demo_run.out
    per_frame = _read_csv(out / "per_frame.csv")
    entries = read_split_file(out / "data" / "splits" / "synth_0300.txt")
    frames = KittiFrames(entries, raw_root=out / "data")
    model = load_shipped_depth_model()
    i = next(k for k, f in enumerate(per_frame) if f["oracle_scale"])
    depth = model.predict_depth(frames.image(i))[0]
    from roadscale.imaging import resize_mask

    mask = resize_mask(read_road_mask(out / "data", entries[i]), depth.shape)
    cal = RoadCalibrator(camera_height=1.65).calibrate(depth, mask, frames.calibration(i).K_for(depth.shape))
    assert cal.ok
    assert float(per_frame[i]["oracle_scale"]) == pytest.approx(1.65 / cal.plane.offset, rel=1e-9)


def test_reports_hold_the_run_numbers_and_the_figures(demo_run):
    out = demo_run.out
    results = json.loads((out / "results.json").read_text())
    markdown = (out / "report.md").read_text()
    page = (out / "report.html").read_text()
    for key, row in results["table1"].items():
        assert f"{row['abs_rel']:.3f}" in markdown, key
        assert f"<td>{row['abs_rel']:.3f}</td>" in page, key
        assert row["label"] in markdown
    for name in ("scale", "qualitative", "road_plane_3d"):
        assert f"({name}.png)" in markdown
        with Image.open(out / f"{name}.png") as im:
            assert im.width > 300 and im.height > 200
    images = re.findall(r'src="data:image/png;base64,([^"]+)"', page)
    assert len(images) == 3
    for data in images:
        Image.open(io.BytesIO(base64.b64decode(data))).verify()
    assert 'src="http' not in page and "<link" not in page  # self-contained
    assert results["frames"] == FRAMES and results["model_card"]["architecture"] == "rtmonodepth-s"


def test_rerun_resumes_from_the_cache(demo_run, tmp_path):
    out = demo_run.out
    before = {p.name: p.stat().st_mtime_ns for p in (out / "cache").iterdir()}
    data = synthetic_data(out / "data", seed=300, num_frames=FRAMES, size=SIZE, workers=1)
    again = run_demo(data, out, log=lambda text: None)
    after = {p.name: p.stat().st_mtime_ns for p in (out / "cache").iterdir()}
    assert before == after  # nothing recomputed
    assert again.rows == demo_run.rows


def _checker():
    spec = importlib.util.spec_from_file_location(
        "check_report_html", ROOT / "scripts" / "check_report_html.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_html_report_in_headless_chromium(demo_run, tmp_path):
    checker = _checker()
    browser = checker.find_chromium()
    if browser is None:
        pytest.skip(
            "chromium is not installed (apt-get install chromium); the page's check needs a real browser"
        )
    page = demo_run.out / "report.html"
    assert checker.images_loaded(page, browser) == (3, 3)
    # A damaged figure is caught: the check can fail.
    broken = tmp_path / "broken.html"
    text = page.read_text()
    start = text.index("base64,") + len("base64,")
    broken.write_text(text[:start] + "AAAA" + text[start + 400 :])
    assert checker.images_loaded(broken, browser) == (2, 3)
    shot = tmp_path / "shot.png"
    checker.screenshot(page, shot, browser, size="1000,1400")
    with Image.open(shot) as im:
        pixels = np.asarray(im.convert("L"), dtype=float)
    assert im.size == (1000, 1400) and pixels.std() > 10  # not a blank page


def test_command_line(tmp_path):
    out = tmp_path / "report"
    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "roadscale",
            "demo",
            "-o",
            str(out),
            "--frames",
            "3",
            "--size",
            "96x320",
            "--workers",
            "1",
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert run.returncode == 0, run.stderr
    assert "Table 1" in run.stdout and "ground detector" in run.stdout
    assert (out / "report.html").is_file()
    bad = subprocess.run(
        [sys.executable, "-m", "roadscale", "demo", "-o", str(out), "--road-model", "x:y"],
        capture_output=True,
        text=True,
    )
    assert bad.returncode == 2 and "--kitti-root" in bad.stderr and "Traceback" not in bad.stderr
    bad = subprocess.run(
        [sys.executable, "-m", "roadscale", "demo", "--kitti-root", str(tmp_path / "nowhere")],
        capture_output=True,
        text=True,
    )
    assert bad.returncode == 2 and "not found" in bad.stderr


def test_shipped_model_is_small_half_precision_and_documented():
    folder = shipped_model_folder()
    files = list(folder.iterdir())
    assert sum(p.stat().st_size for p in files) < 15e6
    import torch

    state = torch.load(folder / "encoder.pth", weights_only=True)
    assert all(
        v.dtype == torch.float16 for v in state.values() if torch.is_tensor(v) and v.is_floating_point()
    )
    model = load_shipped_depth_model()
    assert all(p.dtype == torch.float32 for p in model.parameters())
    card = shipped_model_card()
    assert card["height"] == model.height and card["width"] == model.width
    assert card["commands"] and card["config"]["seed"] == 0 and card["training_minutes"] <= 90
    assert card["fp16_max_relative_depth_difference"] < 1e-2
    import hashlib

    for name, digest in card["sha256"].items():
        assert hashlib.sha256((folder / name).read_bytes()).hexdigest() == digest


@requires_shared
@pytest.mark.slow
def test_real_kitti_frames_with_a_road_network(tmp_path):
    # Drive 0023 (first in the default order) has projected depth but no scans: its oracle row is empty.
    espnetv2 = MODELS / "espnetv2" / "espnetv2_s_2.0_city_1024x512.pth"
    data = kitti_data(KITTI_RAW, road_model=f"espnetv2:{espnetv2}", max_frames=9)
    result = run_demo(data, tmp_path, log=lambda text: None)
    rows = result.rows
    assert rows["gt_median"].frames_used == 9
    assert rows["oracle"].frames_used <= 2  # only the two 0060 frames have a LiDAR road
    assert rows["road"].frames_used >= 7
    assert math.isfinite(rows["road"].errors.abs_rel) and rows["road"].errors.abs_rel < 0.5
    assert "espnetv2" in rows["road"].label
    no_scan = [f for f in result.per_frame if "0023" in f["name"]]
    assert no_scan and all(f["oracle_reason"] == "no_lidar" for f in no_scan)  # issue 12: its own reason


def test_the_drive_goes_through_predict_as_a_video_shown_in_the_report(demo_run):
    import av

    out = demo_run.out
    with av.open(str(out / "data" / "drive.mp4")) as container:
        assert sum(1 for _ in container.decode(video=0)) == FRAMES
    rows = _read_csv(out / "predict" / "calibration.csv")
    assert [int(r["frame_index"]) for r in rows] == list(range(FRAMES))
    assert all(r["camera"].endswith("drive.yaml") for r in rows)
    # The video run's per-frame scale is the evaluation's road scale of the same frame: one method,
    # one camera, whether the frames come from PNG files or the MP4 (H.264 changes pixels a little).
    ours = [float(f["road_scale"]) for f in _read_csv(out / "per_frame.csv")]
    video = [float(r["scale"]) for r in rows]
    assert np.allclose(video, ours, rtol=0.05), (video, ours)
    with av.open(str(out / "depth_video.mp4")) as container:
        frames = [f.to_ndarray(format="rgb24") for f in container.decode(video=0)]
    assert len(frames) == FRAMES and frames[0].shape[1] >= 640
    page = (out / "report.html").read_text()
    clip = re.findall(r'<video[^>]+src="data:video/mp4;base64,([^"]+)"', page)
    assert len(clip) == 1 and base64.b64decode(clip[0]) == (out / "depth_video.mp4").read_bytes()
    assert "(depth_video.mp4)" in (out / "report.md").read_text()
