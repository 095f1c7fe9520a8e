"""``Camera``: one road camera's pinhole intrinsics, image size, height above the road and mounting.

A ``Camera`` is the single description of a camera every stage uses: the framing
crops and resizes it (``cropped``, ``resized``: K follows exactly), the calibrator
takes its height and mounting pitch/roll, and lens distortion, when given, is
undone before the network (``roadscale.camera.undistort``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from ..errors import InputError
from ..geometry import as_intrinsics, rescale_intrinsics
from ..geometry.intrinsics import MIN_FOCAL_FRACTION
from ..nominal import CAMERA_HEIGHT_RANGE, MOUNTING_LIMIT_DEG, NOMINAL_CAMERA_HEIGHT
from ..validation import check_number

# OpenCV imported where used: the command line starts, and the numpy core runs, without loading it.

__all__ = ["Camera", "DISTORTION_LENGTHS", "MIN_FOCAL_FRACTION", "distorted_pixels"]

#: OpenCV's distortion vectors: (k1, k2, p1, p2[, k3[, k4, k5, k6[, s1..s4[, tx, ty]]]]).
DISTORTION_LENGTHS = (4, 5, 8, 12, 14)
#: Over this many image sides, the field of view is under 1.2 deg: a telescope, not a road camera.
MAX_FOCAL_FRACTION = 50.0
MAX_SIDE = 100_000
#: A road camera's height above the road, metres: a small robot's to a mining truck's.
MIN_CAMERA_HEIGHT, MAX_CAMERA_HEIGHT = CAMERA_HEIGHT_RANGE


@dataclass(frozen=True)
class Camera:
    """A forward-facing road camera.

    Attributes:
        fx, fy, cx, cy: pinhole intrinsics in pixels of a ``width`` x ``height`` image
            (pixel centres at integer coordinates, OpenCV convention).
        width, height: the image size the intrinsics are for, pixels.
        camera_height: the camera's height above the road, metres.
        pitch_deg, roll_deg: the nominal mounting orientation to the road (README signs:
            pitch > 0 looks down, roll > 0 right side lower); 0 for a level camera.
        distortion: OpenCV distortion coefficients (k1, k2, p1, p2[, k3, ...]) of the
            original lens, or () for a pinhole (rectified) image.
        fisheye: the distortion is OpenCV's fisheye (equidistant, Kannala-Brandt) model,
            exactly (k1, k2, k3, k4), as ``cv2.fisheye.calibrate`` and ROS ``equidistant`` give it.
        bonnet_row: the first image row (0-based, from the top) that shows the car itself (its
            bonnet or hood, the dashboard), or None when the image shows none of it. The rows
            from it down are not scene: the network is still shown them, but they are never
            road and have no depth.
        name: where the camera came from (a file name), for messages.
        squashed: the camera of an image resized to another aspect ratio (``resized``; the
            ``squash`` framing), whose pixels need not be square: fx and fy may differ by any
            factor. A camera file's never are more than 2x apart.
    """

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int
    camera_height: float = NOMINAL_CAMERA_HEIGHT
    pitch_deg: float = 0.0
    roll_deg: float = 0.0
    distortion: tuple[float, ...] = ()
    fisheye: bool = False
    bonnet_row: int | None = None
    name: str = field(default="camera", compare=False)
    squashed: bool = field(default=False, compare=False, repr=False)

    def __post_init__(self):
        where = f"{self.name}: " if self.name else ""
        self._check_numbers(where)
        self._check_focal_lengths(where)
        # A crop may move the principal point off-centre, but never a whole image away.
        if not (-self.width <= self.cx <= 2 * self.width and -self.height <= self.cy <= 2 * self.height):
            raise InputError(
                f"{where}the principal point ({self.cx:g}, {self.cy:g}) lies far outside the "
                f"{self.width}x{self.height} image: are width/height and cx/cy of the same image?"
            )
        self._check_distortion_fields(where)
        if self.bonnet_row is not None:
            self._check_bonnet_row(where)

    def _set_number(self, where: str, key: str, low=None, high=None, low_open=False, integer=False) -> None:
        try:
            value = check_number(key, getattr(self, key), low, high, low_open=low_open, integer=integer)
        except InputError as exc:
            raise InputError(f"{where}{exc}") from None
        object.__setattr__(self, key, value)

    def _check_numbers(self, where: str) -> None:
        self._set_number(where, "width", 1, MAX_SIDE, integer=True)
        self._set_number(where, "height", 1, MAX_SIDE, integer=True)
        for key in ("fx", "fy"):
            self._set_number(where, key, 0.0, None, low_open=True)
        self._set_number(where, "cx")
        self._set_number(where, "cy")
        self._set_number(where, "camera_height")
        if not MIN_CAMERA_HEIGHT <= self.camera_height <= MAX_CAMERA_HEIGHT:
            # A height in centimetres or decimetres would scale every depth by 10-100x without a word.
            raise InputError(
                f"{where}camera_height={self.camera_height:g} m: a road camera sits {MIN_CAMERA_HEIGHT:g}-"
                f"{MAX_CAMERA_HEIGHT:g} m above the road; give it in metres (165 cm is 1.65)"
            )
        self._set_number(where, "pitch_deg", -MOUNTING_LIMIT_DEG, MOUNTING_LIMIT_DEG)
        self._set_number(where, "roll_deg", -MOUNTING_LIMIT_DEG, MOUNTING_LIMIT_DEG)

    def _check_focal_lengths(self, where: str) -> None:
        for key, side in (("fx", self.width), ("fy", self.height)):
            focal = getattr(self, key)
            if focal > MAX_FOCAL_FRACTION * side:
                raise InputError(
                    f"{where}{key}={focal:g} pixels for a {self.width}x{self.height} image is a field of "
                    "view under 1.2 deg, no road camera's: is the focal length for a larger image, or in "
                    "other units?"
                )
            if focal < MIN_FOCAL_FRACTION * side:
                raise InputError(
                    f"{where}{key}={focal:g} cannot be in pixels for a {self.width}x{self.height} image "
                    f"(a field of view over 174 deg): give the focal length in pixels (a normalised "
                    f"{key} times the image {'width' if key == 'fx' else 'height'}, or focal_mm / pixel_mm)"
                )
        if not self.squashed and not 0.5 <= self.fx / self.fy <= 2.0:
            raise InputError(
                f"{where}fx={self.fx:g} and fy={self.fy:g} differ by more than 2x: one is not in pixels "
                "of this image size"
            )

    def _check_distortion_fields(self, where: str) -> None:
        coefficients = tuple(float(c) for c in self.distortion)
        if not isinstance(self.fisheye, bool):
            raise InputError(f"{where}fisheye must be true or false, got {self.fisheye!r}")
        if self.fisheye and len(coefficients) != 4:
            raise InputError(
                f"{where}a fisheye camera has 4 distortion coefficients (k1, k2, k3, k4), "
                f"got {len(coefficients)}"
            )
        if coefficients and len(coefficients) not in DISTORTION_LENGTHS:
            raise InputError(
                f"{where}distortion must have {', '.join(map(str, DISTORTION_LENGTHS))} OpenCV coefficients "
                f"(k1, k2, p1, p2[, k3, ...]), got {len(coefficients)}"
            )
        if not all(math.isfinite(c) for c in coefficients):
            raise InputError(f"{where}distortion coefficients must be finite, got {list(coefficients)}")
        if coefficients and not any(coefficients) and not self.fisheye:
            coefficients = ()  # all zeros: a pinhole (a fisheye's are the equidistant lens)
        object.__setattr__(self, "distortion", coefficients)
        object.__setattr__(self, "fisheye", bool(coefficients) and self.fisheye)
        if coefficients:
            _check_distortion(self, where)

    def _check_bonnet_row(self, where: str) -> None:
        self._set_number(where, "bonnet_row", 1, self.height, integer=True)
        if self.bonnet_row == self.height:
            object.__setattr__(self, "bonnet_row", None)  # the bottom edge: no bonnet in view
        elif self.bonnet_row is not None and self.bonnet_row <= self.horizon_row():
            raise InputError(
                f"{where}bonnet_row={self.bonnet_row} is above the horizon (row "
                f"{self.horizon_row():.0f}): no road would be left. It is the first row, counted from "
                "the top, that shows the car's own bonnet or dashboard"
            )

    # ---- construction -------------------------------------------------------------------------

    @classmethod
    def from_K(cls, K: np.ndarray, size: tuple[int, int], **kwargs) -> Camera:
        """A camera from a (3, 3) pixel K of an image of ``size`` (H, W); ``kwargs`` as the fields."""
        K = as_intrinsics(K)
        if abs(K[0, 1]) > 1e-9 * K[0, 0]:
            raise InputError(f"K has a skew term ({K[0, 1]:g}); roadscale's cameras have none")
        return cls(
            float(K[0, 0]),
            float(K[1, 1]),
            float(K[0, 2]),
            float(K[1, 2]),
            int(size[1]),
            int(size[0]),
            **kwargs,
        )

    # ---- what it is ---------------------------------------------------------------------------

    @property
    def K(self) -> np.ndarray:
        """(3, 3) float64 pixel intrinsics of the ``size`` image."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def size(self) -> tuple[int, int]:
        """(height, width) in pixels."""
        return (self.height, self.width)

    @property
    def is_distorted(self) -> bool:
        return bool(self.distortion)

    def horizon_row(self) -> float:
        """The image row (pixels, may lie outside the image) where a level road's horizon appears.

        A camera pitched down by p sees the horizontal direction at y = -tan(p) on the unit
        image plane, so the horizon sits at v = cy - fy tan(p).
        """
        return self.cy - self.fy * math.tan(math.radians(self.pitch_deg))

    def road_row(self, distance: float) -> float:
        """The row where a level road at ``distance`` metres ahead (camera Z) appears."""
        p = math.radians(self.pitch_deg)
        # The road point (0, h, distance) in level coordinates, rotated into the pitched camera.
        y = self.camera_height * math.cos(p) - distance * math.sin(p)
        z = self.camera_height * math.sin(p) + distance * math.cos(p)
        return self.cy + self.fy * y / z

    # ---- derived cameras ----------------------------------------------------------------------

    def resized(self, size: tuple[int, int]) -> Camera:
        """The camera of this image resized to ``size`` (H, W) (pixel edges to pixel edges)."""
        K = rescale_intrinsics(self.K, self.size, size)
        aspect_changed = abs(size[1] * self.height - self.width * size[0]) > 0.005 * self.width * size[0]
        bonnet = None
        if self.bonnet_row is not None:
            # The first resized row that holds any of the bonnet's; kept below the horizon's row.
            s = size[0] / self.height
            bonnet = max(math.floor(self.bonnet_row * s + 1e-9), math.floor(self.horizon_row() * s) + 1)
        return replace(
            self,
            fx=K[0, 0],
            fy=K[1, 1],
            cx=K[0, 2],
            cy=K[1, 2],
            width=size[1],
            height=size[0],
            squashed=self.squashed or aspect_changed,
            bonnet_row=bonnet,
        )

    def cropped(self, top: int, left: int, height: int, width: int) -> Camera:
        """The camera of the window [top, top + height) x [left, left + width) of this image.

        The window may extend past the image (padding); the principal point shifts by
        the window's corner. Distortion is dropped: crop undistorted images only.
        """
        if self.is_distorted:
            raise InputError(f"{self.name}: undistort the image before cropping it")
        bonnet = None
        if self.bonnet_row is not None and self.bonnet_row - top < height:
            bonnet = self.bonnet_row - top
            if bonnet <= 0:
                raise InputError(
                    f"{self.name}: the window [{top}, {top + height}) shows only the car's bonnet"
                )
        return replace(
            self, cx=self.cx - left, cy=self.cy - top, width=width, height=height, bonnet_row=bonnet
        )

    def undistorted(self) -> Camera:
        """The same camera after its image's distortion is undone (same K, a pinhole); the bonnet
        starts at the first undistorted row that shows any of it."""
        bonnet = self.bonnet_row
        if bonnet is not None and self.is_distorted:
            us = np.linspace(0.0, self.width - 1.0, 65)
            vs = np.arange(self.height, dtype=np.float64)
            grid = np.stack(np.meshgrid(us, vs), axis=-1).reshape(-1, 2)
            with np.errstate(all="ignore"):
                source_rows = distorted_pixels(self, grid)[:, 1].reshape(len(vs), len(us))
            hit = np.nonzero((np.nan_to_num(source_rows, nan=-1.0) >= bonnet - 0.5).any(axis=1))[0]
            bonnet = int(hit[0]) if len(hit) else None
            if bonnet is not None:
                bonnet = max(bonnet, math.floor(self.horizon_row()) + 1)
        return replace(self, distortion=(), fisheye=False, bonnet_row=bonnet)

    def for_image(self, size: tuple[int, int], source: str = "image") -> Camera:
        """This camera for an image of ``size`` (H, W): itself, or resized if the image is a scaled copy.

        Raises InputError when the aspect ratio differs (another camera, or a crop), naming ``source``.
        """
        h, w = int(size[0]), int(size[1])
        if (h, w) == self.size:
            return self
        if abs((w / h) / (self.width / self.height) - 1.0) > 0.005:
            raise InputError(
                f"{source}: the image is {w}x{h} but its camera ({self.name}) is for "
                f"{self.width}x{self.height} images: give this image's own camera file"
            )
        return self.resized((h, w))

    def as_dict(self) -> dict:
        """The camera file's fields (``roadscale.camera.write_camera_file``)."""
        out: dict[str, object] = {
            "width": self.width, "height": self.height, "fx": self.fx, "fy": self.fy,
            "cx": self.cx, "cy": self.cy, "camera_height": self.camera_height,
            "pitch_deg": self.pitch_deg, "roll_deg": self.roll_deg,
        }  # fmt: skip
        if self.distortion:
            out["distortion"] = list(self.distortion)
        if self.fisheye:
            out["fisheye"] = True
        if self.bonnet_row is not None:
            out["bonnet_row"] = self.bonnet_row
        return out


def distorted_pixels(camera: Camera, pixels: np.ndarray) -> np.ndarray:
    """Where the lens puts what a pinhole with the camera's K sees at ``pixels``.

    Args:
        pixels: (N, 2) float64 (u, v) of the undistorted image, pixels.

    Returns:
        (N, 2) float64 (u, v) of the same rays in the camera's original (distorted) image.
    """
    import cv2

    K = camera.K
    D = np.asarray(camera.distortion, dtype=np.float64)
    rays = np.column_stack([(pixels[:, 0] - camera.cx) / camera.fx, (pixels[:, 1] - camera.cy) / camera.fy])
    if camera.fisheye:
        out = cv2.fisheye.distortPoints(rays.reshape(-1, 1, 2), K, D)
    else:
        points = np.column_stack([rays, np.ones(len(rays))])
        out, _ = cv2.projectPoints(points, np.zeros(3), np.zeros(3), K, D)
    return out.reshape(-1, 2)


def _check_distortion(camera: Camera, where: str) -> None:
    # Coefficients in another order, for another image size or from another model fold the image
    # over itself or map most of it outside the lens's image: the undistorted frames would be
    # garbage, so say so before any frame is read.
    n = 41
    us, vs = np.linspace(0, camera.width - 1, n), np.linspace(0, camera.height - 1, n)
    grid = np.stack(np.meshgrid(us, vs), axis=-1).reshape(-1, 2)
    with np.errstate(all="ignore"):
        mapped = distorted_pixels(camera, grid).reshape(n, n, 2)
    # A real wide-angle calibration's polynomial may turn over in the corners, beyond the
    # calibrated field: only a fold in the central 60% of each side is an error.
    inner = mapped[8:33, 8:33]
    model = "fisheye " if camera.fisheye else ""
    problem = None
    if not np.isfinite(mapped).all():
        problem = "maps part of the image to infinity"
    elif (np.diff(inner[..., 0], axis=1) <= 0).any() or (np.diff(inner[..., 1], axis=0) <= 0).any():
        problem = "folds the image over itself"
    else:
        inside = (
            (mapped[..., 0] >= -0.5)
            & (mapped[..., 0] <= camera.width - 0.5)
            & (mapped[..., 1] >= -0.5)
            & (mapped[..., 1] <= camera.height - 0.5)
        )
        if inside.mean() < 0.5:
            outside = 100 * (1 - inside.mean())
            problem = f"leaves {outside:.0f}% of the undistorted image outside the lens's image"
    if problem:
        order = "k1, k2, k3, k4" if camera.fisheye else "k1, k2, p1, p2, k3"
        raise InputError(
            f"{where}the {model}distortion {list(camera.distortion)} {problem}: check that the "
            f"coefficients are in OpenCV's order ({order}), "
            f"of this lens model and for {camera.width}x{camera.height} images"
        )
