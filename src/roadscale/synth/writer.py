"""Synthetic sequences written in the KITTI raw layout, so every KITTI reader uses them unchanged.

``<root>/2030_01_01/`` holds ``calib_cam_to_cam.txt`` (P_rect_02 = K, S_rect_02,
identity R_rect_00) and ``calib_velo_to_cam.txt``; a root holds several cameras as KITTI holds
several days, one date folder each (the first camera rendered there 2030_01_01, the next
2030_01_02, ...: ``train`` reads drives of several cameras from one root). Each sequence is a
drive ``<date>_drive_<seed>_sync/`` with ``image_02/data/*.png`` (RGB),
``proj_depth/velodyne/image_02/*.npz`` (the sparse 64-beam depth, key
``velodyne_depth``, camera Z: the evaluation's ground truth, like KITTI's),
``depth/*.npy`` (dense float32 depth, metres, 0 = sky), ``semantic/*.png``
(Cityscapes train ids), ``poses.txt`` (camera-to-world, 12 numbers per line),
``truth.jsonl`` (per frame: camera height, pitch, roll, the road's tangent
plane and the window plane, in camera coordinates) and ``camera.yaml`` (the drive's nominal
camera: size, K, height, mounting; what ``roadscale train --framing crop`` frames it by).
``splits/<name>.txt`` lists the frames in the Eigen format.
"""

from __future__ import annotations

import io
import json
import multiprocessing
import os
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
from PIL import Image

from ..camera import Camera, write_camera_file
from ..camera.files import DRIVE_CAMERA_FILE
from ..geometry.intrinsics import MONODEPTH2_KITTI_K_NORMALIZED, intrinsics_from_normalized
from ..io import InputError, atomic_open, save_npy, write_bytes, write_text
from ..kitti.calib import raw_calibration_text, write_raw_calibration
from ..kitti.split import SplitEntry, write_split_file
from ..nominal import NOMINAL_CAMERA_HEIGHT
from .world import SynthWorld

__all__ = ["write_sequence", "claim_camera_folder", "SYNTH_DATE", "drive_folder"]

SYNTH_DATE = "2030_01_01"


def drive_folder(seed: int, date: str = SYNTH_DATE) -> str:
    return f"{date}/{date}_drive_{seed:04d}_sync"


#: Date folders in the order cameras take them: one calibration per camera, as KITTI has one a day.
_DATES = tuple(f"2030_{m:02d}_{d:02d}" for m in range(1, 13) for d in range(1, 29))


def _date_for(root: Path, seed: int | None, calibration: str) -> str:
    """The date folder of this camera under ``root``: the first whose calibration is this camera's,
    else the first without one. A seed already rendered there by another camera is refused (its
    split file would be replaced; None: no seed to check)."""
    mine = free = None
    for date in _DATES:
        path = root / date / "calib_cam_to_cam.txt"
        if not path.is_file():
            free = free or date
        elif path.read_text() == calibration:
            mine = mine or date
        elif seed is not None and (root / drive_folder(seed, date)).is_dir():
            raise InputError(
                f"{root / drive_folder(seed, date)}: seed {seed} is rendered here with "
                "another camera; give another seed or another --out"
            )
    if mine or free:
        return mine or free
    raise InputError(f"{root}: holds {len(_DATES)} cameras already; write to another --out")


def _png(path: Path, array: np.ndarray) -> None:
    buffer = io.BytesIO()
    Image.fromarray(array).save(buffer, format="PNG")
    write_bytes(path, buffer.getvalue(), durable=False)


_WORKER: dict = {}
_THREAD_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")


def _init_worker(seed, speed, camera_height, truck_frames=None, mount=(0.0, 0.0)):
    _WORKER["world"] = SynthWorld(
        seed=seed,
        speed=speed,
        camera_height=camera_height,
        truck_frames=truck_frames,
        mount_pitch_deg=mount[0],
        mount_roll_deg=mount[1],
    )


def _render_and_write(args):
    k, drive_dir, shape, K = args
    frame = _WORKER["world"].render(k, shape, K)
    name = f"{k:010d}"
    _png(drive_dir / "image_02" / "data" / f"{name}.png", frame.rgb)
    _png(drive_dir / "semantic" / f"{name}.png", frame.labels)
    # Frames are many and small: atomic renames, no per-file fsync (see atomic_open).
    save_npy(drive_dir / "depth" / f"{name}.npy", frame.depth, durable=False)
    with atomic_open(
        drive_dir / "proj_depth" / "velodyne" / "image_02" / f"{name}.npz", "wb", durable=False
    ) as f:
        np.savez_compressed(f, velodyne_depth=frame.lidar_depth)
    cam = frame.camera
    normal, offset = frame.window_plane
    truth = {
        "frame": k,
        "camera_height": cam.camera_height,
        "pitch_deg": cam.pitch_deg,
        "roll_deg": cam.roll_deg,
        "road_normal_cam": cam.road_normal_cam.tolist(),
        "window_plane_normal": normal.tolist(),
        "window_plane_offset": float(offset),
    }
    return k, cam.pose[:3].ravel().tolist(), truth, frame.K


def claim_camera_folder(root: str | os.PathLike, camera: Camera) -> str:
    """The date folder ``write_sequence`` gives ``camera``'s drives under ``root``, with its
    calibration written now, so that drives of several cameras may render at once, each process
    finding its camera's folder (claim them one after another first)."""
    calibration = raw_calibration_text(camera.K, tuple(camera.size), "synthetic")
    date = _date_for(Path(root), None, calibration)
    write_raw_calibration(Path(root) / date, calibration)
    return date


def write_sequence(
    root: str | os.PathLike,
    seed: int,
    frames: int,
    shape: tuple[int, int] = (192, 640),
    speed: float = 1.0,
    camera_height: float = NOMINAL_CAMERA_HEIGHT,
    workers: int | None = None,
    progress=None,
    truck_frames: tuple[int, int] | None = None,
    camera: Camera | None = None,
) -> list[SplitEntry]:
    """Render ``frames`` frames of the world of ``seed`` into ``root``; returns the split entries.

    Frames render in ``workers`` processes (default: every core); each file is
    written atomically, and the same seed gives identical files. ``truck_frames`` (start, end)
    puts a truck just ahead in the camera's lane in those frames (``SynthWorld``). ``camera``
    (a pinhole ``roadscale.Camera``) sets the image size, K, the nominal camera height and the
    mounting pitch and roll, in place of ``shape`` and ``camera_height`` (default: Monodepth2's
    KITTI K at ``shape``, level).
    """
    if frames < 1:
        raise InputError(f"frames must be >= 1, got {frames}")
    mount = (0.0, 0.0)
    if camera is not None:
        if camera.is_distorted:
            raise InputError(f"{camera.name}: the synthetic world renders pinhole cameras (no distortion)")
        shape, K, camera_height = camera.size, camera.K, camera.camera_height
        mount = (camera.pitch_deg, camera.roll_deg)
    else:
        K = intrinsics_from_normalized(MONODEPTH2_KITTI_K_NORMALIZED, tuple(shape))
        camera = Camera.from_K(K, tuple(shape), camera_height=camera_height)
    root = Path(root)
    calibration = raw_calibration_text(K, tuple(shape), "synthetic")
    date = _date_for(root, seed, calibration)
    drive_dir = root / drive_folder(seed, date)
    workers = workers or os.cpu_count() or 1
    jobs = [(k, drive_dir, tuple(shape), K) for k in range(frames)]
    results = []
    if workers == 1:
        _init_worker(seed, speed, camera_height, truck_frames, mount)
        iterator = map(_render_and_write, jobs)
        results = list(progress(iterator, frames) if progress else iterator)
    else:
        # Fresh worker processes with one BLAS thread each: forked ones would inherit the parent's
        # thread pool, and two processes each using both cores run slower than one.
        saved = {k: os.environ.get(k) for k in _THREAD_VARS}
        os.environ.update({k: "1" for k in _THREAD_VARS})
        try:
            context = multiprocessing.get_context("spawn")
            pool = ProcessPoolExecutor(
                workers,
                mp_context=context,
                initializer=_init_worker,
                initargs=(seed, speed, camera_height, truck_frames, mount),
            )
            with pool as ex:
                iterator = ex.map(_render_and_write, jobs, chunksize=max(1, frames // (4 * workers)))
                results = list(progress(iterator, frames) if progress else iterator)
        finally:
            for k, v in saved.items():
                if v is None:
                    os.environ.pop(k, None)
                else:
                    os.environ[k] = v
    results.sort(key=lambda r: r[0])
    write_raw_calibration(root / date, calibration)
    write_text(drive_dir / "poses.txt", "".join(" ".join(f"{v:.9e}" for v in r[1]) + "\n" for r in results))
    write_text(drive_dir / "truth.jsonl", "".join(json.dumps(r[2]) + "\n" for r in results))
    write_camera_file(drive_dir / DRIVE_CAMERA_FILE, camera, comment=f"synthetic drive {seed}: nominal")
    entries = [SplitEntry(drive_folder(seed, date), k, "l") for k in range(frames)]
    write_split_file(root / "splits" / f"synth_{seed:04d}.txt", entries)
    return entries
