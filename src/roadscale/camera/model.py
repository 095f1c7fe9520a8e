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
from ..validation import check_number

__all__ = ["Camera", "DISTORTION_LENGTHS", "MIN_FOCAL_FRACTION"]

#: OpenCV's distortion vectors: (k1, k2, p1, p2[, k3[, k4, k5, k6[, s1..s4[, tx, ty]]]]).
DISTORTION_LENGTHS = (4, 5, 8, 12, 14)
#: A focal length under this fraction of the image side means a field of view over 174 deg:
#: a focal given in millimetres or in normalised units, not in pixels.
MIN_FOCAL_FRACTION = 0.05
MAX_SIDE = 100_000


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
        name: where the camera came from (a file name), for messages.
    """

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int
    camera_height: float = 1.65
    pitch_deg: float = 0.0
    roll_deg: float = 0.0
    distortion: tuple[float, ...] = ()
    name: str = field(default="camera", compare=False)

    def __post_init__(self):
        where = f"{self.name}: " if self.name else ""

        def number(key, low=None, high=None, low_open=False, integer=False):
            try:
                value = check_number(key, getattr(self, key), low, high, low_open=low_open, integer=integer)
            except InputError as exc:
                raise InputError(f"{where}{exc}") from None
            object.__setattr__(self, key, value)

        number("width", 1, MAX_SIDE, integer=True)
        number("height", 1, MAX_SIDE, integer=True)
        for key in ("fx", "fy"):
            number(key, 0.0, None, low_open=True)
        number("cx")
        number("cy")
        number("camera_height", 0.0, 100.0, low_open=True)
        number("pitch_deg", -45.0, 45.0)
        number("roll_deg", -45.0, 45.0)
        for key, side in (("fx", self.width), ("fy", self.height)):
            focal = getattr(self, key)
            if focal < MIN_FOCAL_FRACTION * side:
                raise InputError(
                    f"{where}{key}={focal:g} cannot be in pixels for a {self.width}x{self.height} image "
                    f"(a field of view over 174 deg): give the focal length in pixels (a normalised "
                    f"{key} times the image {'width' if key == 'fx' else 'height'}, or focal_mm / pixel_mm)"
                )
        if not 0.5 <= self.fx / self.fy <= 2.0:
            raise InputError(
                f"{where}fx={self.fx:g} and fy={self.fy:g} differ by more than 2x: one is not in pixels "
                "of this image size"
            )
        # A crop may move the principal point off-centre, but never a whole image away.
        if not (-self.width <= self.cx <= 2 * self.width and -self.height <= self.cy <= 2 * self.height):
            raise InputError(
                f"{where}the principal point ({self.cx:g}, {self.cy:g}) lies far outside the "
                f"{self.width}x{self.height} image: are width/height and cx/cy of the same image?"
            )
        coefficients = tuple(float(c) for c in self.distortion)
        if coefficients and len(coefficients) not in DISTORTION_LENGTHS:
            raise InputError(
                f"{where}distortion must have {', '.join(map(str, DISTORTION_LENGTHS))} OpenCV coefficients "
                f"(k1, k2, p1, p2[, k3, ...]), got {len(coefficients)}"
            )
        if not all(math.isfinite(c) for c in coefficients):
            raise InputError(f"{where}distortion coefficients must be finite, got {list(coefficients)}")
        if coefficients and not any(coefficients):
            coefficients = ()  # all zeros: a pinhole
        object.__setattr__(self, "distortion", coefficients)

    # ---- construction -------------------------------------------------------------------------

    @classmethod
    def from_K(cls, K: np.ndarray, size: tuple[int, int], **kwargs) -> Camera:
        """A camera from a (3, 3) pixel K of an image of ``size`` (H, W); ``kwargs`` as the fields."""
        K = as_intrinsics(K)
        if abs(K[0, 1]) > 1e-9 * K[0, 0]:
            raise InputError(f"K has a skew term ({K[0, 1]:g}); roadscale's cameras have none")
        return cls(float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2]),
                   int(size[1]), int(size[0]), **kwargs)  # fmt: skip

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
        return replace(self, fx=K[0, 0], fy=K[1, 1], cx=K[0, 2], cy=K[1, 2], width=size[1], height=size[0])

    def cropped(self, top: int, left: int, height: int, width: int) -> Camera:
        """The camera of the window [top, top + height) x [left, left + width) of this image.

        The window may extend past the image (padding); the principal point shifts by
        the window's corner. Distortion is dropped: crop undistorted images only.
        """
        if self.is_distorted:
            raise InputError(f"{self.name}: undistort the image before cropping it")
        return replace(self, cx=self.cx - left, cy=self.cy - top, width=width, height=height)

    def undistorted(self) -> Camera:
        """The same camera after its image's distortion is undone (same K, a pinhole)."""
        return replace(self, distortion=())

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
        return out
