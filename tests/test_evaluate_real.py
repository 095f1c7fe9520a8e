"""End to end on the real KITTI frames: `roadscale evaluate` as a process, pseudo-predictions from LiDAR."""

import csv
import json
import subprocess
import sys

import numpy as np
import pytest
from conftest import KITTI_OBJECT, KITTI_RAW, ROOT, requires_shared

from roadscale.kitti import KittiFrames, lidar_ground, read_split_file, write_split_file

pytestmark = requires_shared


@pytest.fixture(scope="module")
def pseudo(tmp_path_factory):
    """Drive 0060 every 4th frame and both object frames: GT (camera z) / k as the prediction."""
    root = tmp_path_factory.mktemp("pseudo")
    entries = [e for e in read_split_file(ROOT / "splits" / "shared_frames.txt") if "0023" not in e.folder]
    entries = [e for e in entries if e.folder == "training" or e.frame % 4 == 0]
    write_split_file(root / "split.txt", entries)
    frames = KittiFrames(entries, KITTI_RAW, KITTI_OBJECT.parent, gt_kind="camera_z")
    rng = np.random.default_rng(2024)
    ks, heights = {}, {}
    (root / "pred").mkdir()
    for i, e in enumerate(entries):
        gt, _ = frames.ground_truth(i)
        k = float(rng.uniform(5.0, 50.0))
        np.save(root / "pred" / f"{e.name}.npy", gt / k)
        ks[e.name] = k
        heights[e.name] = lidar_ground(frames.velodyne(i), frames.calibration(i)).window_plane.offset
    return root, entries, ks, heights


def _run(args):
    return subprocess.run(
        [sys.executable, "-m", "roadscale", *args], capture_output=True, text=True, timeout=600
    )


def test_evaluate_recovers_the_scales(pseudo):
    root, entries, ks, heights = pseudo
    out = root / "out"
    args = [
        "evaluate", "--split", str(root / "split.txt"), "--kitti-root", str(KITTI_RAW),
        "--object-root", str(KITTI_OBJECT.parent), "--predictions", str(root / "pred"),
        "--pred-kind", "depth", "--gt-kind", "camera_z", "--road-source", "lidar", "--out", str(out),
    ]  # fmt: skip
    proc = _run(args)
    assert proc.returncode == 0, proc.stderr
    with open(out / "per_frame.csv") as f:
        rows = list(csv.DictReader(f))
    assert [r["name"] for r in rows] == [e.name for e in entries]
    for r in rows:
        k, h = ks[r["name"]], heights[r["name"]]
        assert float(r["gt_median_scale"]) == pytest.approx(k, rel=1e-9)
        assert r["road_ok"] == "True"
        assert float(r["road_scale"]) == pytest.approx(k * 1.65 / h, rel=0.01), r["name"]
    results = json.loads((out / "results.json").read_text())
    assert results["table1"]["gt_median"]["abs_rel"] == pytest.approx(0.0, abs=1e-6)
    assert results["table1"]["road"]["frames_used"] == len(entries)
    # The LiDAR's own depth has no shift to find: scale + shift stays within a few percent of it (the
    # camera's pitch to the road, -0.4 to +0.1 deg here, reads as a shift of -pitch / h).
    shifted = results["table1"]["road_scale_shift"]
    assert shifted["frames_used"] == len(entries) and shifted["abs_rel"] < 0.03
    assert set(results["ablation_distance"]) == {"6", "10", "15", "20", "25", "30", "40", "60", "80"}
    assert (out / "figure1.png").stat().st_size > 10_000
    assert "Table 1" in (out / "results.md").read_text()

    # A rerun resumes from the cache and gives the same numbers.
    again = _run(args)
    assert again.returncode == 0
    assert json.loads((out / "results.json").read_text())["table1"] == results["table1"]


def test_bad_inputs_are_one_line_errors(pseudo, tmp_path):
    root, entries, _, _ = pseudo
    base = [
        "evaluate", "--kitti-root", str(KITTI_RAW), "--object-root", str(KITTI_OBJECT.parent),
        "--pred-kind", "depth", "--road-source", "lidar", "--out", str(tmp_path / "out"),
    ]  # fmt: skip
    # A split line naming a missing frame.
    split = tmp_path / "split.txt"
    split.write_text("2011_09_26/2011_09_26_drive_0060_sync 0000000099 l\n")
    np.save(tmp_path / "three.npy", np.ones((3, 192, 640)))
    proc = _run([*base, "--split", str(split), "--predictions", str(tmp_path / "three.npy")])
    assert proc.returncode == 2 and "holds 3 predictions but the split has 1" in proc.stderr
    assert "Traceback" not in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    np.save(tmp_path / "one.npy", np.ones((1, 192, 640)))
    proc = _run([*base, "--split", str(split), "--predictions", str(tmp_path / "one.npy")])
    assert proc.returncode == 2 and "0000000099" in proc.stderr and "Traceback" not in proc.stderr
    # Predictions of the wrong size.
    good = tmp_path / "good.txt"
    good.write_text(entries[0].line() + "\n")
    np.save(tmp_path / "square.npy", np.ones((1, 300, 300)))
    proc = _run([*base, "--split", str(good), "--predictions", str(tmp_path / "square.npy")])
    assert proc.returncode == 2 and "aspect" in proc.stderr
    assert not (tmp_path / "out" / "results.json").exists()


def test_the_lidar_road_on_a_frame_without_a_scan_is_a_failed_frame(pseudo, tmp_path):
    # Drive 0023's frames have projected depth but no Velodyne scan: the LiDAR road has nothing there.
    root, entries, ks, _ = pseudo
    no_scan = [e for e in read_split_file(ROOT / "splits" / "shared_frames.txt") if "0023" in e.folder][:1]
    split = tmp_path / "split.txt"
    write_split_file(split, [entries[0], *no_scan])
    frames = KittiFrames([entries[0], *no_scan], KITTI_RAW, KITTI_OBJECT.parent, gt_kind="camera_z")
    (tmp_path / "pred").mkdir()
    for i, e in enumerate(frames.entries):
        np.save(tmp_path / "pred" / f"{e.name}.npy", frames.ground_truth(i)[0] / 10.0)
    out = tmp_path / "out"
    proc = _run([
        "evaluate", "--split", str(split), "--kitti-root", str(KITTI_RAW), "--object-root",
        str(KITTI_OBJECT.parent), "--predictions", str(tmp_path / "pred"), "--pred-kind", "depth",
        "--gt-kind", "camera_z", "--road-source", "lidar", "--no-ablations", "--out", str(out),
    ])  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    with open(out / "per_frame.csv") as f:
        rows = list(csv.DictReader(f))
    assert [r["road_ok"] for r in rows] == ["True", "False"]
    assert rows[1]["road_reason"] == "no_lidar"
    results = json.loads((out / "results.json").read_text())
    assert results["table1"]["road"]["frames_used"] == 1 and results["table1"]["road"]["frames_total"] == 2
    assert results["road_failures"] == {"no_lidar": 1}
