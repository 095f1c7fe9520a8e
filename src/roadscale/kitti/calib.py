"""KITTI calibration files: the raw layout's cam_to_cam/velo_to_cam pair and the object layout's single file.

Both give a ``CameraCalibration``: the rectified projection of one colour
camera, the rectifying rotation, the Velodyne-to-camera transform, and the
image size the projection is for.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..geometry.intrinsics import rescale_intrinsics
from ..io import InputError, write_text

__all__ = [
    "CameraCalibration",
    "read_calib_file",
    "load_raw_calibration",
    "load_object_calibration",
    "CAMERA_OF_SIDE",
    "raw_calibration_text",
    "write_raw_calibration",
]

#: Split-file side letter -> KITTI camera index (image_02 is the left colour camera).
CAMERA_OF_SIDE = {"l": 2, "r": 3}


def read_calib_file(path: str | os.PathLike) -> dict[str, np.ndarray | str]:
    """``key: numbers`` lines as float arrays (other values kept as strings); blank lines skipped."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: calibration file not found")
    data: dict[str, np.ndarray | str] = {}
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a text calibration file (binary content)") from None
    for line_no, line in enumerate(text.splitlines(), 1):
        if not line.strip():
            continue
        if ":" not in line:
            raise InputError(f"{path}:{line_no}: expected 'key: values', got {line.strip()!r}")
        key, value = line.split(":", 1)
        value = value.strip()
        try:
            data[key.strip()] = np.array([float(v) for v in value.split()])
        except ValueError:
            data[key.strip()] = value
    return data


def _matrix(data: dict, key: str, shape: tuple[int, int], path: Path) -> np.ndarray:
    if key not in data:
        raise InputError(f"{path}: no {key} in this calibration file")
    value = data[key]
    if not isinstance(value, np.ndarray) or value.size != shape[0] * shape[1]:
        count = value.size if isinstance(value, np.ndarray) else "no"
        raise InputError(f"{path}: {key} must hold {shape[0] * shape[1]} numbers, it holds {count}")
    if not np.all(np.isfinite(value)):
        raise InputError(f"{path}: {key} holds non-finite numbers")
    return value.reshape(shape)


def projection_matrix(data: dict, key: str, path: Path) -> np.ndarray:
    """(3, 4) projection ``key`` of a calibration file, with positive focal lengths (pixels)."""
    P = _matrix(data, key, (3, 4), path)
    if not (P[0, 0] > 0 and P[1, 1] > 0 and P[2, 2] != 0):
        raise InputError(
            f"{path}: {key} has focal lengths fx={P[0, 0]:g}, fy={P[1, 1]:g}; both must be > 0 pixels"
        )
    return P


def image_size_of(data: dict, key: str, path: Path) -> tuple[int, int]:
    """(H, W) from an ``S_rect_0X: W H`` entry."""
    w, h = _matrix(data, key, (1, 2), path)[0]
    if not (w >= 1 and h >= 1 and w == int(w) and h == int(h)):
        raise InputError(f"{path}: {key} must be two whole positive numbers (width height), got {w:g} {h:g}")
    return int(h), int(w)


@dataclass(frozen=True)
class CameraCalibration:
    """One rectified colour camera of KITTI and the Velodyne.

    Attributes:
        P_rect: (3, 4) rectified projection of the camera (pixels of ``image_size``).
        R_rect: (4, 4) rectifying rotation of the reference camera (R_rect_00 / R0_rect).
        T_velo_to_cam: (4, 4) Velodyne -> reference camera.
        image_size: (H, W) of the rectified images P_rect projects into.
        camera: KITTI camera index (2 = left colour, 3 = right colour).
    """

    P_rect: np.ndarray
    R_rect: np.ndarray
    T_velo_to_cam: np.ndarray
    image_size: tuple[int, int]
    camera: int

    @property
    def K(self) -> np.ndarray:
        """(3, 3) pixel intrinsics at ``image_size``."""
        return self.P_rect[:, :3].copy()

    def K_for(self, size: tuple[int, int]) -> np.ndarray:
        """Intrinsics for the image resized to ``size`` (H, W)."""
        return rescale_intrinsics(self.K, self.image_size, size)

    @property
    def velo_to_image(self) -> np.ndarray:
        """(3, 4) projection of homogeneous Velodyne points to homogeneous pixels."""
        return self.P_rect @ self.R_rect @ self.T_velo_to_cam

    @property
    def velo_to_rect_camera(self) -> np.ndarray:
        """(4, 4) Velodyne -> rectified frame of *this* camera (its baseline included).

        P_rect = K [I | t], so the camera's offset from the reference camera is t = K^-1 P_rect[:, 3].
        """
        shift = np.eye(4)
        shift[:3, 3] = np.linalg.solve(self.P_rect[:, :3], self.P_rect[:, 3])
        return shift @ self.R_rect @ self.T_velo_to_cam


def _to_4x4(matrix_3x4: np.ndarray) -> np.ndarray:
    out = np.eye(4)
    out[:3] = matrix_3x4
    return out


def load_raw_calibration(calib_dir: str | os.PathLike, cam: int = 2) -> CameraCalibration:
    """Read ``calib_cam_to_cam.txt`` and ``calib_velo_to_cam.txt`` of a KITTI raw date folder."""
    calib_dir = Path(calib_dir)
    if cam not in (0, 1, 2, 3):
        raise InputError(f"KITTI camera index must be 0-3, got {cam}")
    c2c_path = calib_dir / "calib_cam_to_cam.txt"
    v2c_path = calib_dir / "calib_velo_to_cam.txt"
    cam2cam = read_calib_file(c2c_path)
    velo2cam = read_calib_file(v2c_path)
    R = _matrix(velo2cam, "R", (3, 3), v2c_path)
    T = _matrix(velo2cam, "T", (3, 1), v2c_path)
    R_rect = np.eye(4)
    R_rect[:3, :3] = _matrix(cam2cam, "R_rect_00", (3, 3), c2c_path)
    P_rect = projection_matrix(cam2cam, f"P_rect_0{cam}", c2c_path)
    size = image_size_of(cam2cam, f"S_rect_0{cam}", c2c_path)
    return CameraCalibration(
        P_rect=P_rect,
        R_rect=R_rect,
        T_velo_to_cam=_to_4x4(np.hstack([R, T])),
        image_size=size,
        camera=cam,
    )


def load_object_calibration(
    path: str | os.PathLike, image_size: tuple[int, int], cam: int = 2
) -> CameraCalibration:
    """Read an object-benchmark ``calib/XXXXXX.txt`` (P0-P3, R0_rect, Tr_velo_to_cam).

    The file does not store the image size: pass the (H, W) of the frame's image.
    """
    path = Path(path)
    data = read_calib_file(path)
    R_rect = np.eye(4)
    R_rect[:3, :3] = _matrix(data, "R0_rect", (3, 3), path)
    return CameraCalibration(
        P_rect=projection_matrix(data, f"P{cam}", path),
        R_rect=R_rect,
        T_velo_to_cam=_to_4x4(_matrix(data, "Tr_velo_to_cam", (3, 4), path)),
        image_size=(int(image_size[0]), int(image_size[1])),
        camera=cam,
    )


def raw_calibration_text(K: np.ndarray, shape: tuple[int, int], calib_time: str = "roadscale") -> str:
    """A ``calib_cam_to_cam.txt`` whose rectified cameras 0 and 2 are one pinhole ``K`` of
    ``shape`` (H, W) pixels, with no baseline (the frames of one camera: synthetic or adapted)."""
    h, w = shape
    P = " ".join(f"{v:.12e}" for v in np.hstack([np.asarray(K, dtype=np.float64), np.zeros((3, 1))]).ravel())
    rect = "".join(
        f"S_rect_0{c}: {w:.6e} {h:.6e}\nR_rect_0{c}: 1 0 0 0 1 0 0 0 1\nP_rect_0{c}: {P}\n" for c in (0, 2)
    )
    return f"calib_time: {calib_time}\n{rect}"


def write_raw_calibration(date_dir: str | os.PathLike, calibration: str) -> None:
    """A KITTI raw date folder's calibration: ``calibration`` (``raw_calibration_text``) and a LiDAR
    at the camera (x forward, y left, z up in its own frame)."""
    date_dir = Path(date_dir)
    write_text(date_dir / "calib_cam_to_cam.txt", calibration)
    write_text(date_dir / "calib_velo_to_cam.txt", "R: 0 -1 0 0 0 -1 1 0 0\nT: 0 0 0\n")
