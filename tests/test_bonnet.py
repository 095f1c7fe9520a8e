"""A camera that sees the car's own bonnet (``Camera.bonnet_row``): carried through every crop,
resize and undistortion, never road, no depth; on real frames the painted bonnet no longer moves
the scale."""

from __future__ import annotations

import csv
import os
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest
from conftest import KITTI_RAW, MODELS, requires_shared
from PIL import Image

from roadscale.camera import Camera, Framing, read_camera_file, write_camera_file
from roadscale.camera.bonnet import StaticBottomBand
from roadscale.camera.model import distorted_pixels
from roadscale.errors import InputError
from roadscale.io import read_rgb
from roadscale.synth import SynthWorld

DASHCAM = Camera(700.0, 700.0, 639.5, 359.5, 1280, 720, camera_height=1.3, pitch_deg=3.0, bonnet_row=610)


def test_the_bonnet_row_follows_crops_and_resizes_and_stays_below_the_horizon():
    assert DASHCAM.cropped(100, 40, 600, 1200).bonnet_row == 510
    assert DASHCAM.cropped(0, 0, 600, 1280).bonnet_row is None  # the window ends above it
    with pytest.raises(InputError, match="shows only the car's bonnet"):
        DASHCAM.cropped(615, 0, 100, 1280)
    # The first resized row that holds any bonnet row: 610 * 0.25 = 152.5 -> row 152.
    assert DASHCAM.resized((180, 320)).bonnet_row == 152
    assert DASHCAM.resized((1440, 2560)).bonnet_row == 1220
    assert replace(DASHCAM, bonnet_row=720).bonnet_row is None  # the bottom edge: none in view
    with pytest.raises(InputError, match="above the horizon .row 323.: no road would be left"):
        replace(DASHCAM, bonnet_row=300)
    for bad in (0, 721, 610.5):
        with pytest.raises(InputError, match="bonnet_row"):
            replace(DASHCAM, bonnet_row=bad)


def test_the_bonnet_row_of_a_distorted_lens_is_where_the_undistorted_image_first_shows_it():
    barrel = replace(DASHCAM, distortion=(-0.30, 0.09, 0.0, 0.0, 0.0))
    row = barrel.undistorted().bonnet_row
    us = np.linspace(0, barrel.width - 1, 257)

    def source_rows(v: int) -> np.ndarray:
        return distorted_pixels(barrel, np.column_stack([us, np.full_like(us, v)]))[:, 1]

    # That row shows some of the bonnet (rows >= 610 of the lens's image), the row above none.
    assert source_rows(row).max() >= 609.5 and source_rows(row - 1).max() < 609.5
    assert row != 610  # the lens bends it: the distorted row is not the undistorted one


def test_the_camera_file_keeps_the_bonnet_row_in_every_format_that_can_say_it(tmp_path):
    write_camera_file(tmp_path / "cam.yaml", DASHCAM)
    assert read_camera_file(tmp_path / "cam.yaml") == DASHCAM
    ros = tmp_path / "ros.yaml"
    ros.write_text(
        "height: 720\nwidth: 1280\nD: []\nK: [700, 0, 639.5, 0, 700, 359.5, 0, 0, 1]\n"
        "pitch_deg: 3.0\nbonnet_row: 610\n"
    )
    assert read_camera_file(ros).bonnet_row == 610
    (tmp_path / "bad.yaml").write_text((tmp_path / "cam.yaml").read_text().replace("610", "300"))
    with pytest.raises(InputError, match="bad.yaml: bonnet_row=300 is above the horizon"):
        read_camera_file(tmp_path / "bad.yaml")


@pytest.mark.parametrize("mode", ["crop", "squash", "focal", "pad"])
def test_the_bonnet_is_on_the_grid_but_never_valid_and_has_no_depth_at_input_resolution(mode):
    view = Framing((64, 192), mode).view(DASHCAM)
    valid = view.valid_grid()
    r0, r1, c0, c1 = view.part
    g0, g1, _, _ = view.grid_part
    # A grid row is valid exactly when the input rows it is resized from are all above the bonnet.
    for g in range(g0, g1):
        last_input_row = r0 + (g + 1 - g0) * (r1 - r0) / (g1 - g0)
        assert valid[g].any() == (last_input_row <= DASHCAM.bonnet_row + 1e-9), (mode, g)
    full = view.to_image(np.ones(view.grid, dtype=np.float32))
    assert np.isnan(full[DASHCAM.bonnet_row :]).all()
    assert np.isfinite(full[r0 : min(r1, DASHCAM.bonnet_row), c0:c1]).all()


def _paint_bonnet(image: np.ndarray) -> tuple[np.ndarray, int]:
    # A dark bonnet whose edge curves up to 80% of the height in the middle, with the sky's
    # reflection along the edge: the ground detector took it for the road.
    H, W = image.shape[:2]
    x = (np.arange(W) - W / 2) / (W / 2)
    edge = (0.80 * H + 0.12 * H * x**2).astype(int)
    rows = np.arange(H)[:, None]
    paint = (60.0 + 50.0 * (rows - edge) / np.maximum(H - edge, 1))[..., None] * np.array([0.9, 0.92, 1.0])
    paint = np.where(((rows - edge) < 6)[..., None], 0.5 * paint + 100.0, paint)
    out = np.where((rows >= edge)[..., None], paint, image)
    return np.clip(out, 0, 255).astype(np.uint8), int(edge.min())


@requires_shared
def test_a_dashcam_bonnet_on_real_frames_no_longer_moves_the_scale(tmp_path):
    drive = KITTI_RAW / "2011_09_26" / "2011_09_26_drive_0023_sync" / "image_02" / "data"
    kitti = read_camera_file(KITTI_RAW / "2011_09_26" / "calib_cam_to_cam.txt")
    drive_frames = {f"000000000{i}.png": read_rgb(drive / f"000000000{i}.png") for i in range(7)}
    frames = {name: drive_frames[name] for name in ("0000000003.png", "0000000005.png")}
    top = _paint_bonnet(next(iter(frames.values())))[1]
    # One run of three folders: clean frames and painted ones with the bonnet's row in the camera
    # file, and the whole drive painted without it.
    cameras = {
        "clean": replace(kitti, bonnet_row=top),
        "painted": replace(kitti, bonnet_row=top),
        "plain": kitti,
    }
    for folder, camera in cameras.items():
        (tmp_path / folder).mkdir()
        write_camera_file(tmp_path / folder / "camera.yaml", camera)
        for name, rgb in (drive_frames if folder == "plain" else frames).items():
            Image.fromarray(rgb if folder == "clean" else _paint_bonnet(rgb)[0]).save(
                tmp_path / folder / name
            )
    out = tmp_path / "out"
    proc = subprocess.run(
        [sys.executable, "-m", "roadscale", "predict", *(tmp_path / f for f in cameras), "-o", out,
         "--depth-model", MODELS / "rtmonodepth-s" / "mono_640x192", "--road-source", "ground"],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    with open(out / "calibration.csv") as f:
        rows = {(r["image"].split(os.sep)[-2], r["image"].split(os.sep)[-1]): r for r in csv.DictReader(f)}
    assert len(rows) == 11 and all(r["ok"] == "True" for r in rows.values())
    for name in frames:
        clean, painted, plain = (float(rows[(f, name)]["scale"]) for f in cameras)
        # The network still sees the bonnet, but the road and the scale come from above it.
        assert abs(painted / clean - 1) < 0.015, (name, painted, clean)
        depth = np.load(out / "depth" / f"painted_{name[:-4]}.npy")
        assert np.isnan(depth[top:]).all() and np.isfinite(depth[:top]).mean() > 0.99
        road = np.asarray(Image.open(out / "road" / f"painted_{name[:-4]}.png")) > 0
        grid_bonnet = int(top * road.shape[0] / kitti.height)
        assert road[:grid_bonnet].any() and not road[grid_bonnet:].any()
    # Without the bonnet's row the ground detector takes some of the bonnet for road (frame 5: +8%).
    moved = max(
        abs(float(rows[("plain", n)]["scale"]) / float(rows[("clean", n)]["scale"]) - 1) for n in frames
    )
    assert moved > 0.04, moved
    # and the run says so: the painted drive's bottom rows never changed while its road moved.
    warnings = [line for line in proc.stdout.splitlines() if line.startswith("warning:")]
    assert len(warnings) == 1 and f"{os.sep}plain:" in warnings[0], proc.stdout
    said = " ".join(proc.stdout.split())  # the console wraps long lines
    suggested = int(said.split("--bonnet-row ")[1].split(" ")[0])
    assert top - 16 <= suggested <= top, (suggested, top)


def _drive(seed: int, frames: int = 10) -> list[np.ndarray]:
    camera = Camera(300.0, 300.0, 239.5, 134.5, 480, 270, camera_height=1.4, pitch_deg=2.0)
    world = SynthWorld(seed=seed, mount_pitch_deg=2.0, camera_height=1.4)
    return [world.render(k, camera.size, camera.K, lidar=False).rgb for k in range(frames)]


def _band(frames) -> int | None:
    band = StaticBottomBand()
    for rgb in frames:
        band.update(rgb)
    return band.row()


def test_a_band_that_never_changes_along_the_bottom_of_a_drive_is_found_and_nothing_else_is():
    drive = _drive(305)
    painted = [_paint_bonnet(rgb) for rgb in drive]
    top = painted[0][1]
    row = _band([rgb for rgb, _ in painted])
    assert row is not None and top - 2 * 270 / 90 <= row <= top, (row, top)  # a thumbnail row or two
    assert _band(drive) is None  # the road moves down to the bottom edge
    assert _band([painted[0][0]] * 10) is None  # a car standing still: nothing moves at all
    assert _band([rgb for rgb, _ in painted[:4]]) is None  # too few frames to tell
    # A dashcam's burnt-in date and speed in one corner is not a bonnet.
    stamped = [rgb.copy() for rgb in drive]
    for rgb in stamped:
        rgb[240:, :120] = 255
    assert _band(stamped) is None


def test_a_bonnet_row_above_the_horizon_is_one_line_and_nothing_written(tmp_path):
    folder = tmp_path / "frames"
    folder.mkdir()
    Image.fromarray(np.full((720, 1280, 3), 90, dtype=np.uint8)).save(folder / "a.png")
    write_camera_file(folder / "camera.yaml", replace(DASHCAM, bonnet_row=None))
    proc = subprocess.run(
        [sys.executable, "-m", "roadscale", "predict", folder, "-o", tmp_path / "out", "--bonnet-row", "200",
         "--depth-model", "shipped"],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "a.png" in lines[0] and "bonnet_row=200 is above the horizon" in lines[0], (
        lines
    )
    assert not (tmp_path / "out").exists()
