"""Framing: which window of a camera's image the depth network sees, and how K follows.

A network trained at ``w x h`` learnt one aspect ratio, one horizon placement and one focal
length; an image of another shape, squashed to ``w x h``, shows it a distorted scene, and one
of another focal length cropped to ``w x h`` a magnified one.

- ``auto`` (default): ``focal`` for a network at least 320 pixels wide, ``crop`` for a smaller
  one. Measured (docs/cameras.md): KITTI's RT-MonoDepth-S at 640x192 on real KITTI frames cut to
  narrower lenses is far better with ``focal`` (GT-median Abs Rel 0.195-0.214 against 0.27-0.32
  cropped); the shipped 64x192 network on the synthetic cameras is better cropped (a narrow lens
  at its training focal is left too few of its 192 columns).
- ``crop``: the largest window of the network's aspect inside the image.
  A tall image keeps its full width and loses rows: the window is placed so that the
  horizon row (from K and the mounting pitch) sits at ``horizon_fraction`` of its height,
  as in the training images, then lowered if needed so that the level road
  ``near_road_m`` ahead stays in view, and kept inside the image. A wide image keeps its
  full height and loses columns about the principal point.
- ``pad``: the smallest window of the network's aspect that holds the whole image (black
  padding, the horizon placed as for crop where the padding allows); padded pixels are
  never road and have no depth.
- ``squash``: the whole image resized to ``w x h`` (roadscale 0.1's behaviour, and
  Monodepth2's evaluation's).
- ``focal``: the image resized so that the network sees it at its training focal length
  (objects the size, and the road rows where, it learnt them), principal point and horizon
  where the training images had them; what falls outside the grid is cropped, what the
  image does not cover is padding, but never under the image's bottom row (the window moves
  up instead: the road stays in view). A narrow lens is shown smaller with black around it, a
  wide one is cropped to its centre.
- ``fit``: the whole image at (nearly) the training focal length on a grid of its own, each side
  a multiple of 32 (``_fit_window``): no padding, no crop beyond a few rows or columns. Measured
  (docs/cameras.md): worse than ``focal`` wherever the grid differs much from the network's (a
  taller field of view: 23-51%), even on the narrowest lens; ``auto`` never picks it. Torch only.

``FramedView.camera`` is the camera of the network's grid: K of the window's image part, resized
onto the grid pixels it covers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from PIL import Image

from ..errors import InputError
from ..imaging import resize_mask
from ..validation import check_choice, check_number
from .model import Camera

# OpenCV imported where used: the command line starts, and the numpy core runs, without loading it.

__all__ = ["FRAMINGS", "Framing", "FramedView"]

FRAMINGS = ("auto", "crop", "squash", "pad", "focal", "fit")
# auto: the smallest network width that gets the focal framing.
FOCAL_MIN_GRID_WIDTH = 320

# Monodepth2's KITTI K as fractions of the image (fx / w, fy / h): every network here trained at it.
MONODEPTH2_FOCAL = (0.58, 1.92)
#: ``fit``'s grid: multiples of this (five halvings in the encoders here), at least
#: ``FIT_MIN_SIDE`` a side, at most ``FIT_MAX_AREA`` times the network's own grid in pixels.
FIT_MULTIPLE = 32
FIT_MIN_SIDE = 64
FIT_MAX_AREA = 4.0
#: ``auto``'s crop (a network narrower than ``FOCAL_MIN_GRID_WIDTH``) gives way to pad where crop
#: would show a lens at over this many times the training focal length. The shipped 64x192 network
#: on the synthetic cameras (benchmarks/right_metres.py, ours Abs Rel crop / pad): 1.11x 0.186 /
#: 0.192, 1.36x 0.219 / 0.241, 1.93x 0.287 / 0.291, and a 2464x2056 lens at f 3894 (2.72x) 0.679
#: with a scale on 9 of 20 frames / 0.248 on all 20.
CROP_MAX_FOCAL_RATIO = 2.0
# KITTI's rectified colour images: principal point (cx / w, cy / h) = (609.6 / 1242, 172.9 / 375),
# cameras level, so the horizon is at cy.
KITTI_CENTRE = (0.491, 0.461)


@dataclass(frozen=True)
class FramedView:
    """The window of one camera's image that the network sees.

    The window may extend past the image (padding, black on the grid): the network is shown
    the image's part of it, resized onto the grid rectangle that part covers; the rest of the
    grid is black and has no depth.

    Attributes:
        top, left, height, width: the window in input pixels (it may extend past the
            image: padding).
        image_size: (H, W) of the input image.
        grid: (h, w) of the network's input.
        camera: the camera of the (h, w) grid (K of the image part, resized onto its rectangle).
        part: (r0, r1, c0, c1) the input pixels the network sees (the window inside the image).
        grid_part: (r0, r1, c0, c1) the grid pixels they are resized onto (the whole grid
            unless the window has padding).
        bonnet_row: the input image's first row showing the car itself (``Camera.bonnet_row``),
            or None. The network still sees those rows (measured: a network shown the bonnet
            predicts the scene above it better than one shown the rows above alone,
            benchmarks/bonnet.py); they are never road and have no depth.
        mode: the framing that made the window ("crop", "focal", ...: ``auto`` resolved).
        training_horizon: where that framing takes the training images' horizon to be, as a
            fraction of the grid's height from the top (``camera.domain`` measures from it).
        training_focal: the training images' fx / w (``focal_ratio`` is measured against it).
    """

    top: int
    left: int
    height: int
    width: int
    image_size: tuple[int, int]
    grid: tuple[int, int]
    camera: Camera
    part: tuple[int, int, int, int]
    grid_part: tuple[int, int, int, int]
    bonnet_row: int | None = None
    mode: str = ""
    training_horizon: float = KITTI_CENTRE[1]
    training_focal: float = MONODEPTH2_FOCAL[0]

    @classmethod
    def of_window(
        cls,
        camera: Camera,
        top: int,
        left: int,
        height: int,
        width: int,
        grid: tuple[int, int],
        mode: str = "",
        training_horizon: float = KITTI_CENTRE[1],
        training_focal: float = MONODEPTH2_FOCAL[0],
    ) -> FramedView:
        """The view of the window [top, top + height) x [left, left + width) of ``camera``'s images."""
        H, W = camera.size
        h, w = grid
        part = (max(top, 0), min(top + height, H), max(left, 0), min(left + width, W))
        if part[0] >= part[1] or part[2] >= part[3]:
            raise InputError(f"{camera.name}: the framing's window misses the image")

        # The part's edges on the grid, to whole pixels (a padded window's part is resized onto
        # them, so the grid's K is the part's, exactly).
        def edges(first: int, last: int, origin: int, scale: float, size: int) -> tuple[int, int]:
            a = min(round((first - origin) * scale), size - 1)
            return a, max(round((last - origin) * scale), a + 1)  # at least one grid pixel

        grid_part = (
            *edges(part[0], part[1], top, h / height, h),
            *edges(part[2], part[3], left, w / width, w),
        )
        shown = camera.cropped(part[0], part[2], part[1] - part[0], part[3] - part[2])
        on_grid = shown.resized((grid_part[1] - grid_part[0], grid_part[3] - grid_part[2]))
        grid_camera = on_grid.cropped(-grid_part[0], -grid_part[2], h, w)
        return cls(
            top, left, height, width, (H, W), (h, w), grid_camera, part, grid_part, camera.bonnet_row, mode,
            training_horizon, training_focal,
        )  # fmt: skip

    @property
    def K(self) -> np.ndarray:
        """(3, 3) intrinsics of the network's grid."""
        return self.camera.K

    @property
    def focal_ratio(self) -> float:
        """The focal length the grid shows the network, over the training images' (per grid width)."""
        return self.camera.fx / self.grid[1] / self.training_focal

    @property
    def padded(self) -> bool:
        """Whether the window extends past the image (part of the grid is black)."""
        return self.grid_part != (0, self.grid[0], 0, self.grid[1])

    def window(self, image: np.ndarray) -> np.ndarray:
        """The part of an (H, W[, C]) image the network sees, at input resolution (no padding)."""
        H, W = self.image_size
        if image.shape[:2] != (H, W):
            raise InputError(f"image is {image.shape[1]}x{image.shape[0]}, the framing is for {W}x{H}")
        r0, r1, c0, c1 = self.part
        return image[r0:r1, c0:c1]

    def to_grid(self, window: np.ndarray) -> np.ndarray:
        """(h, w, 3) uint8: the network's input from ``window``'s image part (Lanczos, as PIL and
        Monodepth2 resize), black where the window is padding."""
        h, w = self.grid
        r0, r1, c0, c1 = self.grid_part
        resized = np.array(Image.fromarray(window).resize((c1 - c0, r1 - r0), Image.Resampling.LANCZOS))
        if not self.padded:
            return resized
        out = np.zeros((h, w, 3), dtype=np.uint8)
        out[r0:r1, c0:c1] = resized
        return out

    def mask_to_grid(self, mask: np.ndarray) -> np.ndarray:
        """(h, w) bool: a mask of the image part, on the grid (False on padding)."""
        r0, r1, c0, c1 = self.grid_part
        out = np.zeros(self.grid, dtype=bool)
        out[r0:r1, c0:c1] = resize_mask(mask, (r1 - r0, c1 - c0))
        return out

    def valid_grid(self) -> np.ndarray:
        """(h, w) bool: grid pixels that show the scene (False on padding and on any grid row that
        holds some of the car's bonnet)."""
        r0, r1, c0, c1 = self.grid_part
        out = np.zeros(self.grid, dtype=bool)
        out[r0:r1, c0:c1] = True
        if self.camera.bonnet_row is not None:
            out[self.camera.bonnet_row :] = False
        return out

    def to_image(self, values: np.ndarray, fill: float = np.nan) -> np.ndarray:
        """(h, w) grid values at the input image's resolution: bilinear onto the image part.

        Pixels outside the window (cropped away) and on the car's bonnet are ``fill``. Interpolate
        disparity, not depth (Monodepth2's evaluation resizes the disparity).
        """
        import cv2

        values = np.asarray(values, dtype=np.float32)
        if values.shape != self.grid:
            raise InputError(f"grid values must be {self.grid}, got {values.shape}")
        g0, g1, g2, g3 = self.grid_part
        r0, r1, c0, c1 = self.part
        resized = cv2.resize(values[g0:g1, g2:g3], (c1 - c0, r1 - r0), interpolation=cv2.INTER_LINEAR)
        out = np.full(self.image_size, fill, dtype=np.float32)
        out[r0:r1, c0:c1] = resized
        if self.bonnet_row is not None:
            out[self.bonnet_row :] = fill
        return out


@dataclass(frozen=True)
class Framing:
    """How images are framed for a network of input size ``grid`` (h, w).

    Args:
        grid: (h, w) the network's input size.
        mode: "auto" (resolved from the grid: ``mode`` then holds "focal" or "crop"),
            "crop", "squash", "pad" or "focal".
        horizon_fraction: where the horizon sits in the training images, as a fraction of
            their height from the top (0.5: Monodepth2's KITTI K has cy = 0.5 h, the cameras
            level; KITTI's rectified images have it at 0.46).
        near_road_m: crop keeps the level road this far ahead in view, so that the
            calibration window (Z < 30 m) keeps 10-30 m of road whatever the focal length
            (KITTI's bottom row sees the road about 6 m ahead).
        training_focal: (fx / w, fy / h) of the training images' K, for ``focal``
            (Monodepth2's KITTI K, which Monodepth2's, RT-MonoDepth's and the shipped network
            trained at).
        training_centre: where ``focal`` puts the principal point's column and the horizon's
            row, as fractions of the width and height: where the training images had them
            (KITTI's).
    """

    grid: tuple[int, int]
    mode: str = "auto"
    horizon_fraction: float = 0.5
    near_road_m: float = 10.0
    training_focal: tuple[float, float] = MONODEPTH2_FOCAL
    training_centre: tuple[float, float] = KITTI_CENTRE
    #: Whether ``mode`` was "auto" (resolved in ``__post_init__``; ``view`` may still choose per camera).
    auto: bool = field(default=False, init=False)

    def __post_init__(self):
        check_choice("framing", self.mode, FRAMINGS)
        check_number("horizon_fraction", self.horizon_fraction, 0.0, 1.0)
        check_number("near_road_m", self.near_road_m, 0.0, 1000.0, low_open=True)
        u, v = (check_number("training_centre", c, 0.0, 1.0) for c in self.training_centre)
        object.__setattr__(self, "training_centre", (float(u), float(v)))
        h, w = (check_number("grid", v, 1, None, integer=True) for v in self.grid)
        object.__setattr__(self, "grid", (int(h), int(w)))
        if self.mode == "auto":
            object.__setattr__(self, "auto", True)
            object.__setattr__(self, "mode", "focal" if w >= FOCAL_MIN_GRID_WIDTH else "crop")
        fx, fy = (check_number("training_focal", v, 0.0, 100.0, low_open=True) for v in self.training_focal)
        object.__setattr__(self, "training_focal", (float(fx), float(fy)))

    def view(self, camera: Camera) -> FramedView:
        """The window of ``camera``'s (undistorted) images and the network grid's camera.

        ``auto``'s crop gives way to pad for a lens that crop would show the network at over
        ``CROP_MAX_FOCAL_RATIO`` times its training focal length.
        """
        if camera.is_distorted:
            raise InputError(f"{camera.name}: frame undistorted images (camera.undistorted())")
        view = self._view(camera, self.mode)
        if self.auto and self.mode == "crop" and view.focal_ratio > CROP_MAX_FOCAL_RATIO:
            view = self._view(camera, "pad")
        return view

    def _view(self, camera: Camera, mode: str) -> FramedView:
        top, left, height, width, grid = _WINDOWS[mode](self, camera)
        # The training horizon a view is measured from (``camera.domain``): crop's horizon_fraction,
        # where it places the horizon; the others' training_centre row. (pad places it by
        # horizon_fraction too, but its domain gap, and so its widening, was measured from
        # training_centre: benchmarks/right_metres.py's pad rows.)
        horizon = self.horizon_fraction if mode == "crop" else self.training_centre[1]
        return FramedView.of_window(
            camera, top, left, height, width, grid, mode, horizon, self.training_focal[0]
        )


# Each framing is a function of the framing's settings and the camera that gives the window
# (top, left, height, width) of the image the network is shown and the grid (h, w) it is shown
# on (the network's own, but for ``fit``); ``_WINDOWS`` is their one registry (adding a framing:
# a function and an entry, and its name in ``FRAMINGS``).


def _squash_window(framing: Framing, camera: Camera) -> tuple[int, int, int, int]:
    H, W = camera.size
    return 0, 0, H, W


def _focal_window(framing: Framing, camera: Camera) -> tuple[int, int, int, int]:
    """The window a training image of the grid's size would span at this camera's focal."""
    H, W = camera.size
    width = max(1, round(camera.fx / framing.training_focal[0]))
    height = max(1, round(camera.fy / framing.training_focal[1]))
    left = round(camera.cx + 0.5 - framing.training_centre[0] * width)
    top = round(camera.horizon_row() + 0.5 - framing.training_centre[1] * height)
    # Within 1% of the image's own extent and place: the image's (KITTI's own frames are shown
    # whole, with no black line on an edge the network never saw; the focal and the placement
    # move by under 1%).
    if abs(width - W) <= 0.01 * W and abs(left) <= 0.01 * W:
        width, left = W, 0
    if abs(height - H) <= 0.01 * H and abs(top) <= 0.01 * H:
        height, top = H, 0
    # Never padding under the image's bottom row: that is where the road is, and a black band there
    # hides it from the network and the road source (a 2464x2056 lens at f 3894, horizon placed at
    # the training images' 46%, lost its bottom 67 rows: Abs Rel 0.403 against 0.198 with its
    # horizon at its own row). The window moves up instead; what it lacks is padded above.
    return min(top, H - height), left, height, width


def _fit_window(framing: Framing, camera: Camera) -> tuple[int, int, int, int, tuple[int, int]]:
    """The whole image near the training focal length, on a grid of its own: the image resized as
    ``focal`` resizes it, each side rounded to a multiple of ``FIT_MULTIPLE`` (at most
    ``FIT_MAX_AREA`` times the network's grid), then one resize factor for both axes that covers
    that grid (so no padding, and no stretch: the focal length moves by under half a multiple
    over the shorter side, 4% at 192 rows) and the window the part of the image that grid shows
    (a few rows or columns cut, placed as ``focal`` places them, inside the image)."""
    h, w = framing.grid
    H, W = camera.size
    scale = framing.training_focal[0] * w / camera.fx  # grid pixels an input pixel
    scale *= math.sqrt(min(1.0, FIT_MAX_AREA * h * w / (W * H * scale * scale)))
    if min(W, H) * scale < FIT_MIN_SIDE:
        raise InputError(
            f"{camera.name}: {W}x{H} at the network's training focal length is {W * scale:.0f}x"
            f"{H * scale:.0f} pixels, under the {FIT_MIN_SIDE}-pixel side 'fit' needs; use --framing "
            "focal or squash"
        )
    # Each side a multiple below or above its size at the training focal; of the four grids, the
    # one whose covering resize is nearest that focal.
    sides = [
        {max(1, math.floor(n * scale / FIT_MULTIPLE)), math.ceil(n * scale / FIT_MULTIPLE)} for n in (W, H)
    ]
    cover, grid_w, grid_h = min(
        (
            (max(gw * FIT_MULTIPLE / W, gh * FIT_MULTIPLE / H), gw * FIT_MULTIPLE, gh * FIT_MULTIPLE)
            for gw in sides[0]
            for gh in sides[1]
        ),
        key=lambda c: abs(math.log(c[0] / scale)),
    )
    if (grid_h, grid_w) == framing.grid:  # the network's own grid: focal's window where it needs no padding
        top, left, height, width = _focal_window(framing, camera)
        if top >= 0 and left >= 0 and top + height <= H and left + width <= W:
            return top, left, height, width, framing.grid
    width, height = min(W, round(grid_w / cover)), min(H, round(grid_h / cover))
    left = _clamp(round(camera.cx + 0.5 - width / 2), 0, W - width)
    top = _clamp(round(camera.horizon_row() + 0.5 - framing.training_centre[1] * height), 0, H - height)
    return top, left, height, width, (grid_h, grid_w)


def _aspect_window(framing: Framing, camera: Camera, inside: bool) -> tuple[int, int, int, int]:
    """The grid's aspect: inside the image (crop: the horizon and the near road kept in view) or
    around it (pad: the whole image, black beyond it)."""
    h, w = framing.grid
    H, W = camera.size
    aspect = w / h
    wide = W / H > aspect
    if inside == wide:  # full height; the window's width from the aspect
        height, width, top = H, max(1, round(H * aspect)), 0
        left = round(camera.cx + 0.5 - width / 2)
        left = _clamp(left, 0, W - width) if inside else _clamp(left, W - width, 0)
        return top, left, height, width
    width, height, left = W, max(1, round(W / aspect)), 0  # full width; rows placed by the horizon
    wanted = camera.horizon_row() + 0.5 - framing.horizon_fraction * height
    if not inside:
        return _clamp(round(wanted), H - height, 0), left, height, width
    near = camera.road_row(framing.near_road_m)
    if math.isfinite(near):
        wanted = max(wanted, near + 1.0 - height)
    return _clamp(round(wanted), 0, H - height), left, height, width


_WINDOWS = {
    "squash": lambda framing, camera: (*_squash_window(framing, camera), framing.grid),
    "focal": lambda framing, camera: (*_focal_window(framing, camera), framing.grid),
    "crop": lambda framing, camera: (*_aspect_window(framing, camera, inside=True), framing.grid),
    "pad": lambda framing, camera: (*_aspect_window(framing, camera, inside=False), framing.grid),
    "fit": _fit_window,
}


def _clamp(value: float, low: int, high: int) -> int:
    return int(min(max(value, low), high))
