"""Output folders you can trust, with real processes: locks, kill -9 and resume, reruns after changes."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch
from PIL import Image

from roadscale.networks import DepthModel, build_depth_networks, save_depth_model

CAM = ["--intrinsics", "200,200,180,60"]


def _roadscale(*args, **kwargs):
    return subprocess.Popen(
        [sys.executable, "-m", "roadscale", *map(str, args)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        **kwargs,
    )


def _run(*args, timeout=300):
    return subprocess.run(
        [sys.executable, "-m", "roadscale", *map(str, args)], capture_output=True, text=True, timeout=timeout
    )


def _one_line_error(proc, fragment, code=2):
    assert proc.returncode == code, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and fragment in lines[0] and "Traceback" not in proc.stderr, proc.stderr


def _tree(root: Path) -> dict[str, str]:
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def _model(folder: Path, seed: int) -> Path:
    torch.manual_seed(seed)
    encoder, decoder = build_depth_networks("rtmonodepth-s")
    save_depth_model(folder, DepthModel(encoder, decoder, 64, 192, "rtmonodepth-s"))
    return folder


@pytest.fixture(scope="module")
def frames(tmp_path_factory):
    """24 synthetic road frames (a real render of the synthetic world) and the shipped network."""
    root = tmp_path_factory.mktemp("frames")
    from roadscale.pretrained import shipped_model_folder
    from roadscale.synth import write_sequence

    write_sequence(root / "kitti", 3, 24, (192, 640), workers=1)
    images = sorted((root / "kitti").rglob("image_02/data/*.png"))
    assert len(images) == 24
    # The drive folder: predict finds its calibration beside it. The shipped (synthetic-trained)
    # network calibrates these frames, so depth files are written too.
    drive = images[0].parents[2]
    return {"images": images, "folder": drive, "model": shipped_model_folder(), "root": root}


def _predict_args(frames, out, *extra):
    return [
        "predict",
        frames["folder"],
        "--depth-model",
        frames["model"],
        "--out",
        out,
        "--batch-size",
        "3",
        *extra,
    ]


def _wait_until_stopped(pid: int, timeout=10.0) -> None:
    """Until every thread of ``pid`` is stopped (state T in /proc), so its files stop changing."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        states = [(Path(task) / "stat").read_text().rsplit(")", 1)[1].split()[0]
                  for task in Path(f"/proc/{pid}/task").iterdir()]  # fmt: skip
        if all(state == "T" for state in states):
            time.sleep(0.05)
            return
        time.sleep(0.005)
    raise AssertionError("the process did not stop")


def _wait_for_lines(path: Path, count: int, proc, timeout=120.0) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if path.is_file() and path.read_text().count("\n") >= count:
            return
        if proc.poll() is not None:
            raise AssertionError(f"the run ended before {count} frames: {proc.stderr.read()}")
        time.sleep(0.005)
    raise AssertionError("timed out")


@pytest.fixture(scope="module")
def reference(frames, tmp_path_factory):
    out = tmp_path_factory.mktemp("ref") / "out"
    proc = _run(*_predict_args(frames, out))
    assert proc.returncode == 0, proc.stderr
    return out


def test_a_second_process_is_refused_and_the_first_finishes(frames, reference, tmp_path):
    out = tmp_path / "out"
    first = _roadscale(*_predict_args(frames, out))
    try:
        _wait_for_lines(out / "frames.jsonl", 1, first)
        first.send_signal(signal.SIGSTOP)  # hold it, lock and all, while the second one tries
        _wait_until_stopped(first.pid)  # the signal is asynchronous: a write may still finish first
        before = _tree(out)
        second = _run(*_predict_args(frames, out, "--resume"))
        _one_line_error(second, "another roadscale process")
        assert _tree(out) == before
    finally:
        first.send_signal(signal.SIGCONT)
    assert first.wait(timeout=300) == 0
    assert _tree(out) == _tree(reference)


@pytest.mark.parametrize("after_lines", [0, 1, 5, 11, 17])
def test_kill_9_then_resume_gives_the_uninterrupted_outputs(frames, reference, tmp_path, after_lines):
    out = tmp_path / "out"
    proc = _roadscale(*_predict_args(frames, out))
    if after_lines:
        _wait_for_lines(out / "frames.jsonl", after_lines, proc)
    else:
        deadline = time.monotonic() + 60
        while not (out / "manifest.json").is_file() and time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.002)
    proc.kill()
    proc.wait()
    killed = _tree(out)
    assert killed != _tree(reference), "the run finished before it was killed"
    resumed = _run(*_predict_args(frames, out, "--resume"))
    assert resumed.returncode == 0, resumed.stderr
    assert _tree(out) == _tree(reference)
    assert not list(out.rglob("*.tmp"))


def test_a_cut_off_log_line_and_a_stray_temporary_file_are_mended(frames, reference, tmp_path):
    out = tmp_path / "out"
    assert _run(*_predict_args(frames, out)).returncode == 0
    log = out / "frames.jsonl"
    lines = log.read_text().splitlines()
    log.write_text("\n".join(lines[:7]) + "\n" + lines[7][: len(lines[7]) // 2])  # killed mid-line
    run_id = json.loads((out / "manifest.json").read_text())["run_id"]
    # What an interrupted atomic write of this run leaves (io.atomic names it with the run's id) ...
    (out / "depth" / f".0000000002.npy.rs-{run_id}.k2j4h1x0.tmp").write_bytes(b"half a file")
    # ... and temporary files that are not this run's: a user's, another run's, in a folder it did not make.
    theirs = [out / "depth" / ".0000000002.npy.abc.tmp", out / ".notes.tmp",
              out / "mine" / f".x.rs-{run_id}.y.tmp", out / "depth" / ".x.rs-0123456789ab.y.tmp"]  # fmt: skip
    for path in theirs:
        path.parent.mkdir(exist_ok=True)
        path.write_bytes(b"not roadscale's to delete")
    (out / "calibration.csv").unlink()
    resumed = _run(*_predict_args(frames, out, "--resume"))
    assert resumed.returncode == 0, resumed.stderr
    assert "reused" in resumed.stdout
    for path in theirs:
        assert path.read_bytes() == b"not roadscale's to delete"
        path.unlink()
    (out / "mine").rmdir()
    assert _tree(out) == _tree(reference)


def test_resume_refuses_other_settings_and_overwrite_starts_clean(frames, tmp_path):
    out = tmp_path / "out"
    assert _run(*_predict_args(frames, out)).returncode == 0
    before = _tree(out)
    _one_line_error(_run(*_predict_args(frames, out, "--resume", "--camera-height", "1.4")), "camera_height")
    other = _model(tmp_path / "other_model", 1)
    args = ["predict", frames["folder"], "--depth-model", other, "--out", out, "--resume"]
    _one_line_error(_run(*args), "depth_model")
    assert _tree(out) == before
    assert len(list((out / "depth").glob("*.npy"))) > 12
    # --overwrite with one other image: the old run's per-frame files go, nothing of it is left.
    sky = tmp_path / "sky.png"
    rows_of_sky = np.linspace(120, 230, 120, dtype=np.uint8)[:, None, None]  # not blank: a gradient
    Image.fromarray(np.broadcast_to(rows_of_sky, (120, 360, 3)).copy()).save(sky)
    (out / "notes.txt").write_text("the user's notes beside the run")  # not the run's: kept
    (out / "depth" / "mine").mkdir()
    again = _run("predict", sky, "--depth-model", frames["model"], *CAM, "--out", out, "--overwrite")
    assert again.returncode == 0, again.stderr
    assert (out / "notes.txt").read_text() == "the user's notes beside the run"
    (out / "notes.txt").unlink()
    rows = json.loads((out / "calibration.json").read_text())
    assert [r["frame"] for r in rows] == ["sky"]
    for sub in ("depth", "vis", "road"):  # a folder no frame wrote to is not made
        assert not (out / sub).exists() or {p.stem for p in (out / sub).iterdir()} <= {"sky"}
    assert sorted(p.name for p in (out / "vis").iterdir()) == ["sky.png"]
    assert len((out / "frames.jsonl").read_text().splitlines()) == 1


def test_frames_are_keyed_by_input_path_and_content(frames, tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    a.mkdir()
    b.mkdir()
    src = frames["images"]
    (a / "x.png").write_bytes(src[0].read_bytes())
    (b / "x.png").write_bytes(src[12].read_bytes())
    out = tmp_path / "out"
    # The same image given twice is one row.
    first = _run("predict", a / "x.png", a / "x.png", "--depth-model", frames["model"], *CAM, "--out", out)
    assert first.returncode == 0, first.stderr
    assert len(json.loads((out / "calibration.json").read_text())) == 1
    depth_a = np.load(out / "depth" / "x.npy") if (out / "depth" / "x.npy").exists() else None
    vis_a = (out / "vis" / "x.png").read_bytes()
    # Another image with the same file name is computed, not taken from the log.
    second = _run("predict", b / "x.png", "--depth-model", frames["model"], *CAM, "--out", out, "--resume")
    assert second.returncode == 0, second.stderr
    assert "reused" not in second.stdout
    assert (out / "vis" / "x.png").read_bytes() != vis_a
    # An image changed in place is computed again.
    (b / "x.png").write_bytes(src[0].read_bytes())
    third = _run("predict", b / "x.png", "--depth-model", frames["model"], *CAM, "--out", out, "--resume")
    assert third.returncode == 0 and "reused" not in third.stdout
    assert (out / "vis" / "x.png").read_bytes() == vis_a
    if depth_a is not None:
        np.testing.assert_array_equal(np.load(out / "depth" / "x.npy"), depth_a)
    # ... and the first image again: its log entry no longer owns the files named x, so it is redone.
    fourth = _run("predict", a / "x.png", "--depth-model", frames["model"], *CAM, "--out", out, "--resume")
    assert fourth.returncode == 0 and "reused" not in fourth.stdout
    fifth = _run("predict", a / "x.png", "--depth-model", frames["model"], *CAM, "--out", out, "--resume")
    assert "1 reused" in fifth.stdout


def test_evaluate_after_the_weights_change_in_place_gives_the_new_table(frames, tmp_path):
    root = frames["root"] / "kitti"
    split = root / "splits" / "synth_0003.txt"
    model = _model(tmp_path / "model", 5)
    args = ["evaluate", "--split", split, "--kitti-root", root, "--depth-model", model, "--road-source",
            "ground", "--no-ablations"]  # fmt: skip
    out = tmp_path / "eval"
    proc = subprocess.run([sys.executable, "-m", "roadscale", *map(str, args), "--out", str(out)],
                          capture_output=True, text=True, timeout=600)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    first = json.loads((out / "results.json").read_text())["table1"]
    # Replace the weights in place (same folder, same file names), then rerun into the same folder.
    _model(model, 6)
    proc = subprocess.run([sys.executable, "-m", "roadscale", *map(str, args), "--out", str(out)],
                          capture_output=True, text=True, timeout=600)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    second = json.loads((out / "results.json").read_text())["table1"]
    fresh_out = tmp_path / "fresh"
    proc = subprocess.run([sys.executable, "-m", "roadscale", *map(str, args), "--out", str(fresh_out)],
                          capture_output=True, text=True, timeout=600)  # fmt: skip
    fresh = json.loads((fresh_out / "results.json").read_text())["table1"]
    assert second != first
    assert second == fresh


def test_the_demo_renders_again_when_the_render_options_change(tmp_path):
    from roadscale.demo.sources import synthetic_data

    data = synthetic_data(tmp_path, seed=301, num_frames=2, size=(64, 192), camera_height=1.65, workers=1)
    image = data.frames.image_path(0)
    first = image.read_bytes()
    stamp = image.stat().st_mtime_ns
    synthetic_data(tmp_path, seed=301, num_frames=2, size=(64, 192), camera_height=1.65, workers=1)
    assert image.stat().st_mtime_ns == stamp  # same options: reused
    synthetic_data(tmp_path, seed=301, num_frames=2, size=(64, 192), camera_height=1.3, workers=1)
    assert image.read_bytes() != first  # another camera height: rendered again
    assert os.path.exists(tmp_path / "render_0301.json")


def test_predict_temporal_adds_a_scale_for_every_frame(frames, tmp_path):
    out = tmp_path / "out"
    proc = _run(*_predict_args(frames, out, "--temporal", "offline"))
    assert proc.returncode == 0, proc.stderr
    rows = json.loads((out / "calibration.json").read_text())
    assert all(r["fused_scale"] > 0 and r["fused_scale_low"] <= r["fused_scale"] <= r["fused_scale_high"]
               for r in rows)  # fmt: skip
    assert {r["fused_flag"] for r in rows} <= {"measured", "gated", "filled"}
    ok = [r for r in rows if r["ok"]]
    assert all(r["scale_low"] < r["scale"] < r["scale_high"] for r in ok)
    header = (out / "calibration.csv").read_text().splitlines()[0]
    assert header.endswith("fused_scale,fused_scale_low,fused_scale_high,fused_flag")


def test_overwrite_never_deletes_a_folder_that_was_not_a_run(frames, tmp_path):
    """A folder with no manifest is not a run: --overwrite refuses it and its files stay as they were."""
    out = tmp_path / "thesis"
    (out / "depth").mkdir(parents=True)
    (out / "depth" / "results.npy").write_bytes(b"a year of work")
    (out / ".draft.tmp").write_text("a temporary file of the user's")
    before = _tree(out)
    for flag in ("--overwrite", "--resume"):
        _one_line_error(_run(*_predict_args(frames, out, flag)), "not a roadscale run")
        assert _tree(out) == before


def _mount_small_disk(path: Path, size: str) -> bool:
    path.mkdir()
    done = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)], capture_output=True
    )
    return done.returncode == 0


def test_a_full_disk_names_the_file_keeps_what_was_written_and_resumes(frames, reference, tmp_path):
    disk = tmp_path / "disk"
    if not _mount_small_disk(disk, "1500k"):
        pytest.skip("mounting a small tmpfs needs root (CI and this project's machines run as root)")
    try:
        out = disk / "out"
        proc = _run(*_predict_args(frames, out))
        lines = proc.stderr.strip().splitlines()
        assert proc.returncode == 2 and len(lines) == 1, proc.stderr
        assert "no space left on the device" in lines[0] and f"{out}/" in lines[0] and "--resume" in lines[0]
        logged = [json.loads(line)["key"] for line in (out / "frames.jsonl").read_text().splitlines()]
        assert 0 < len(logged) < 20
        kept = _tree(out)
        for name, digest in kept.items():  # every finished frame's files are whole, as in the full run
            if name.startswith(("depth/", "vis/", "road/")):
                assert digest == _tree(reference)[name], name
        assert not list(out.rglob("*.tmp"))
        copy = tmp_path / "resumed"
        shutil.copytree(out, copy)  # the same run on a disk with room
    finally:
        subprocess.run(["umount", str(disk)], check=True)
    resumed = _run(*_predict_args(frames, copy, "--resume"))
    assert resumed.returncode == 0, resumed.stderr
    assert _tree(copy) == _tree(reference)
