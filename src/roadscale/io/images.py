"""Reading and writing depth maps, disparities and masks as files.

- depth/disparity: ``.npy`` (float, (H, W)), or a KITTI-style 16-bit PNG
  holding metres x 256 (0 = no value).
- masks: PNG, any non-zero pixel is True (or a label image with a class id).
"""

from __future__ import annotations

import contextlib
import os
import warnings
from pathlib import Path

import numpy as np
from PIL import Image, ImageOps, UnidentifiedImageError

from ..errors import InputError
from .atomic import write_bytes

# matplotlib, OpenCV imported where used: the command line starts, and the numpy core runs, without
# loading them.

__all__ = [
    "InputError",
    "read_depth_file",
    "read_mask_png",
    "read_rgb",
    "write_depth_png16",
    "write_png",
    "depth_from_disparity",
    "colorize",
]

KITTI_PNG_DEPTH_SCALE = 256.0


#: Frames (images and video frames alike) smaller than this a side cannot hold a road a network
#: can see: 52x16 video frames got scales 1.6-2x off with intervals that excluded the truth.
MIN_IMAGE_SIDE = 32


def check_frame_size(path: str | os.PathLike, height: int, width: int, what: str = "image") -> None:
    """InputError naming ``path`` when a frame of (height, width) is under ``MIN_IMAGE_SIDE`` a side."""
    if min(height, width) < MIN_IMAGE_SIDE:
        raise InputError(
            f"{path}: the {what} is {width}x{height}; at least {MIN_IMAGE_SIDE} pixels a side are needed "
            "to see a road (use a larger recording)"
        )


#: Larger images are refused before decoding (a PNG header can claim any size).
MAX_IMAGE_PIXELS = 100_000_000


@contextlib.contextmanager
def _open_image(path: Path, what: str, decode: bool = True):
    """PIL image of ``path`` with every decoding problem turned into one InputError naming the file.

    ``decode=False`` reads the header only (size and mode), for a quick check of many files.
    """
    if not path.is_file():
        raise InputError(f"{path}: no such {what} file")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", Image.DecompressionBombWarning)
            with Image.open(path) as im:
                if im.width * im.height > MAX_IMAGE_PIXELS:
                    raise InputError(
                        f"{path}: claims {im.width}x{im.height} pixels, more than the "
                        f"{MAX_IMAGE_PIXELS:,} roadscale decodes; resize it first"
                    )
                if decode:
                    im.load()
                yield im
    except InputError:
        raise
    except (Image.DecompressionBombError, Image.DecompressionBombWarning):
        raise InputError(f"{path}: the image is too large to decode safely; resize it first") from None
    except (UnidentifiedImageError, OSError, EOFError, ValueError, SyntaxError) as exc:
        raise InputError(f"{path}: not a readable {what} ({exc.__class__.__name__}: {exc})") from None


def probe_image(path: str | os.PathLike) -> tuple[int, int]:
    """(H, W) of an image from its header alone; InputError if unreadable, too large or too small."""
    path = Path(path)
    with _open_image(path, "image", decode=False) as im:
        size = (im.width, im.height) if _orientation(im) in _TRANSPOSING else (im.height, im.width)
    check_frame_size(path, *size)
    return size


#: EXIF orientations (5-8) that swap width and height when the image is turned upright.
_TRANSPOSING = (5, 6, 7, 8)


def _orientation(im: Image.Image) -> int:
    """The EXIF orientation tag (1: upright; a phone's portrait JPEG says 6 or 8).

    A PNG's EXIF is read only when it came before the pixels (``im.info``): Pillow's
    ``getexif`` decodes a whole PNG to look behind them, which would make the header check of a
    folder of frames decode every frame.
    """
    try:
        if im.format == "PNG":
            raw = im.info.get("exif")
            if not raw:
                return 1
            exif = Image.Exif()
            exif.load(raw)
            return int(exif.get(0x0112, 1))
        return int(im.getexif().get(0x0112, 1))
    except (ValueError, TypeError, OSError, SyntaxError, KeyError):
        return 1  # an unreadable EXIF block: the pixels as stored


def _to_uint8(array: np.ndarray) -> np.ndarray:
    """8-bit values of an integer or float image: 16-bit keeps its top byte; floats are taken in
    [0, 1], or in [0, 255] or [0, 65535] when their largest value says that is their range."""
    if array.dtype == np.uint8:
        return array
    if array.dtype == np.uint16 or (array.dtype.kind in "iu" and array.max(initial=0) > 255):
        return (np.clip(array, 0, 65535).astype(np.uint32) >> 8).astype(np.uint8)
    if array.dtype.kind in "iub":
        return np.clip(array, 0, 255).astype(np.uint8)
    values = np.nan_to_num(array.astype(np.float64), nan=0.0, posinf=0.0, neginf=0.0)
    top = float(values.max(initial=0.0))
    full = 1.0 if top <= 1.0 else 255.0 if top <= 255.0 else 65535.0
    return (np.clip(values / full, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)


def read_rgb(path: str | os.PathLike) -> np.ndarray:
    """(H, W, 3) uint8 RGB image; InputError if the file is missing, unreadable or too small.

    Palette, grey, alpha and CMYK images are converted to RGB (alpha dropped);
    16-bit images keep their top 8 bits (a 16-bit PNG is not read as white). An EXIF
    orientation is applied, so the image is upright as every viewer (and ``cv2.imread``,
    which calibration tools use) shows it; ``probe_image`` gives the same size.
    """
    path = Path(path)
    with _open_image(path, "image") as im:
        if _orientation(im) != 1:
            im = ImageOps.exif_transpose(im)
        if im.mode in ("I;16", "I;16B", "I;16L", "I", "F"):
            array = _to_uint8(np.asarray(im))
            rgb = np.repeat(array[..., None], 3, axis=2)
        elif im.mode == "RGB":
            rgb = np.asarray(im)
        else:
            rgb = np.asarray(im.convert("RGB"))
    check_frame_size(path, *rgb.shape[:2])
    return np.ascontiguousarray(rgb)


def read_depth_file(path: str | os.PathLike, kind: str) -> np.ndarray:
    """(H, W) float64 array from .npy or a 16-bit PNG.

    ``kind`` says what the file holds and must be given: "depth" (returned
    as is; PNGs are divided by 256) or "disparity" (returned as is; the
    caller converts, see ``depth_from_disparity``). Structured, complex,
    boolean and object arrays are refused.
    """
    if kind not in ("depth", "disparity"):
        raise InputError(f"say whether {path} holds 'depth' or 'disparity' (got {kind!r})")
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such file")
    suffix = path.suffix.lower()
    if suffix == ".npy":
        try:
            array = np.load(path, allow_pickle=False)
        except (ValueError, OSError, EOFError) as exc:
            reason = "empty or cut off" if isinstance(exc, EOFError) else str(exc)
            raise InputError(f"{path}: not a readable .npy array ({reason})") from None
        if not isinstance(array, np.ndarray) or array.dtype.kind not in "iuf":
            dtype = getattr(array, "dtype", type(array).__name__)
            raise InputError(f"{path}: holds {dtype} values; a {kind} map must hold real numbers")
        array = np.squeeze(array)
        if array.ndim != 2:
            raise InputError(f"{path}: expected an (H, W) map, got shape {array.shape}")
        if min(array.shape) < 2:
            raise InputError(f"{path}: the map is {array.shape[0]}x{array.shape[1]}, too small to calibrate")
        return array.astype(np.float64)
    if suffix == ".png":
        with _open_image(path, "PNG") as im:
            array = np.asarray(im)
        if array.dtype != np.uint16 and array.dtype != np.int32:
            raise InputError(f"{path}: expected a 16-bit PNG (KITTI depth, metres x 256), got {array.dtype}")
        return array.astype(np.float64) / KITTI_PNG_DEPTH_SCALE
    raise InputError(f"{path}: unsupported depth file type {suffix!r} (use .npy or 16-bit .png)")


def depth_from_disparity(disparity: np.ndarray) -> np.ndarray:
    """1 / disparity where disparity > 0, else 0 (no depth)."""
    disparity = np.asarray(disparity, dtype=np.float64)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(np.isfinite(disparity) & (disparity > 0), 1.0 / disparity, 0.0)


def read_mask_png(path: str | os.PathLike, road_class: int | None = None) -> np.ndarray:
    """(H, W) bool road mask from an image file.

    Without ``road_class``: a pixel is road when it is non-zero in any colour
    channel (grey, palette colours, RGB: road drawn in green counts). An alpha
    channel that is not constant is part of the mask: where the colour is
    black everywhere the alpha alone is the mask, else a pixel needs both.
    With ``road_class``: a single-channel label image (grey or palette index);
    pixels equal to it are road. A colour image with ``road_class`` is refused
    (which channel holds the label would be a guess).
    """
    path = Path(path)
    with _open_image(path, "mask image") as im:
        mode = im.mode
        if road_class is not None:
            if mode not in ("L", "P", "I", "I;16", "I;16B", "I;16L", "1"):
                raise InputError(
                    f"{path}: a label image must have one channel (grey or palette), this one is {mode}; "
                    "save the class ids as a grey PNG"
                )
            return np.asarray(im) == road_class
        if mode == "P":
            im = im.convert("RGBA")
        elif mode == "LA":
            im = im.convert("RGBA")
        array = np.asarray(im)
    if array.ndim == 2:
        return array != 0
    colour = array[..., :3] if array.shape[2] >= 3 else array[..., :1]
    road = np.any(colour != 0, axis=2)
    if array.shape[2] in (2, 4):
        alpha = array[..., -1]
        if alpha.min() != alpha.max():
            road = alpha != 0 if not road.any() else road & (alpha != 0)
    return road


def _png_bytes(array: np.ndarray) -> bytes:
    """PNG of a uint8 / uint16 (H, W) or uint8 (H, W, 3) RGB array.

    OpenCV's encoder at zlib level 1 with one PNG filter for every row instead of libpng's
    per-row choice: "up" for 16-bit depth (15 ms at 1242x375, 6% smaller than the per-row
    choice; PIL's default took 96 ms), none for 8-bit colour maps and masks (half the time, and
    smaller). Any PNG reader reads them.
    """
    import cv2

    if array.ndim == 3:
        array = np.ascontiguousarray(array[..., ::-1])  # OpenCV writes BGR
    row_filter = cv2.IMWRITE_PNG_FILTER_UP if array.dtype == np.uint16 else cv2.IMWRITE_PNG_FILTER_NONE
    params = [cv2.IMWRITE_PNG_COMPRESSION, 1, cv2.IMWRITE_PNG_FILTER, row_filter]
    ok, encoded = cv2.imencode(".png", array, params)
    if not ok:
        raise InputError(f"could not encode a {array.dtype} {array.shape} array as PNG")
    return encoded.tobytes()


def write_png(path: str | os.PathLike, array: np.ndarray, durable: bool = True) -> None:
    """Write a uint8 (H, W) / (H, W, 3) or bool array as PNG, atomically (``durable``: fsync too)."""
    array = np.asarray(array)
    if array.dtype == bool:
        array = array.astype(np.uint8) * 255
    write_bytes(path, _png_bytes(array), durable)


def write_depth_png16(path: str | os.PathLike, depth: np.ndarray, durable: bool = True) -> None:
    """KITTI-style 16-bit PNG: round(metres x 256), 0 where no depth; clipped at 255.99 m."""
    write_bytes(path, _png_bytes(depth_png16_values(depth)), durable)


def depth_png16_values(depth: np.ndarray) -> np.ndarray:
    """(H, W) uint16 round(metres x 256) clipped to [1, 65535], 0 where not finite or not positive.

    In the depth's own float type: x 256 is exact in binary floating point, so float32 depth
    rounds exactly as in float64, at a third of the time.
    """
    depth = np.asarray(depth)
    if depth.dtype not in (np.float32, np.float64):
        depth = depth.astype(np.float64)
    with np.errstate(invalid="ignore", over="ignore"):
        valid = np.isfinite(depth) & (depth > 0)
        values = np.clip(np.rint(depth * KITTI_PNG_DEPTH_SCALE), 1, 65535)
    values[~valid] = 0
    return values.astype(np.uint16)


def colorize(values: np.ndarray, vmin: float | None = None, vmax: float | None = None, cmap: str = "magma"):
    """(H, W) values -> (H, W, 3) uint8 through a matplotlib colour map (NaN -> black).

    Defaults: vmin the 1st and vmax the 95th percentile of the finite values,
    as Monodepth2 shows inverse depth.
    """
    from matplotlib import colormaps

    values = np.asarray(values, dtype=np.float64)
    finite = np.isfinite(values)
    if not finite.any():
        return np.zeros(values.shape + (3,), dtype=np.uint8)
    lo = np.percentile(values[finite], 1) if vmin is None else vmin
    hi = np.percentile(values[finite], 95) if vmax is None else vmax
    scaled = np.clip((values - lo) / max(hi - lo, 1e-12), 0.0, 1.0)
    # matplotlib's own lookup (index floor(x N), the top value in the last bin), on its table once.
    table = colormaps[cmap]
    lut = (table(np.arange(table.N))[:, :3] * 255).astype(np.uint8)
    index = np.minimum((np.where(finite, scaled, 0.0) * table.N).astype(np.intp), table.N - 1)
    rgb = lut[index]
    rgb[~finite] = 0
    return rgb
