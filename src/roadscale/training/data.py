"""Training samples for monocular self-supervision: a target frame and its neighbours.

One dataset for KITTI raw (a user's full KITTI with an Eigen-Zhou split file,
the real frames in ../shared) and the synthetic world: anything in the KITTI
raw layout with a split file. A sample holds frames {0, -1, +1} at the
training size and its scales, their colour-jittered copies (network input),
and the intrinsics of every scale.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np
import torch
from PIL import Image
from torch.utils.data import Dataset

from ..camera import Camera, FramedView, Framing, read_camera_file
from ..camera.files import DRIVE_CAMERA_FILE
from ..geometry.orientation import normal_from_pitch_roll
from ..io import InputError
from ..kitti import KittiFrames, SplitEntry
from ..nominal import NOMINAL_CAMERA_HEIGHT

__all__ = ["MonoDataset", "ColorJitterParams", "color_jitter", "TRAIN_FRAMINGS", "drive_camera"]

#: How training images are framed: the whole image resized (Monodepth2's), or the window
#: ``predict --framing crop`` shows the network (the grid's aspect, placed by the horizon).
TRAIN_FRAMINGS = ("squash", "crop")


@dataclass(frozen=True)
class ColorJitterParams:
    """Monodepth2's augmentation: brightness, contrast, saturation +-0.2, hue +-0.1, with probability 0.5."""

    brightness: float = 0.2
    contrast: float = 0.2
    saturation: float = 0.2
    hue: float = 0.1
    probability: float = 0.5


def _rgb_to_hsv(x: torch.Tensor):
    r, g, b = x[0], x[1], x[2]
    maxc, _ = x.max(0)
    minc, _ = x.min(0)
    v = maxc
    delta = maxc - minc
    s = torch.where(maxc > 0, delta / torch.clamp(maxc, min=1e-8), torch.zeros_like(maxc))
    dc = torch.clamp(delta, min=1e-8)
    rc, gc, bc = (maxc - r) / dc, (maxc - g) / dc, (maxc - b) / dc
    h = torch.where(maxc == r, bc - gc, torch.where(maxc == g, 2.0 + rc - bc, 4.0 + gc - rc))
    h = torch.where(delta > 0, (h / 6.0) % 1.0, torch.zeros_like(h))
    return h, s, v


def _hsv_to_rgb(h, s, v):
    i = torch.floor(h * 6.0)
    f = h * 6.0 - i
    p, q, t = v * (1 - s), v * (1 - s * f), v * (1 - s * (1 - f))
    i = i.long() % 6
    r = torch.stack([v, q, p, p, t, v])[i, torch.arange(h.shape[0])[:, None], torch.arange(h.shape[1])]
    g = torch.stack([t, v, v, q, p, p])[i, torch.arange(h.shape[0])[:, None], torch.arange(h.shape[1])]
    b = torch.stack([p, p, t, v, v, q])[i, torch.arange(h.shape[0])[:, None], torch.arange(h.shape[1])]
    return torch.stack([r, g, b])


def color_jitter(
    images: list[torch.Tensor], factors: tuple[float, float, float, float]
) -> list[torch.Tensor]:
    """Apply the same brightness, contrast, saturation and hue change to (3, H, W) images in [0, 1]."""
    brightness, contrast, saturation, hue = factors
    out = []
    for x in images:
        x = torch.clamp(x * brightness, 0, 1)
        gray = (0.299 * x[0] + 0.587 * x[1] + 0.114 * x[2]).mean()
        x = torch.clamp((x - gray) * contrast + gray, 0, 1)
        gray_img = 0.299 * x[0] + 0.587 * x[1] + 0.114 * x[2]
        x = torch.clamp((x - gray_img) * saturation + gray_img, 0, 1)
        if hue != 0:
            h, s, v = _rgb_to_hsv(x)
            x = _hsv_to_rgb((h + hue) % 1.0, s, v)
        out.append(x)
    return out


def drive_camera(frames: KittiFrames, index: int, camera_height: float = NOMINAL_CAMERA_HEIGHT) -> Camera:
    """The camera of frame ``index``'s drive: the drive folder's ``camera.yaml`` when it has one
    (``roadscale synth`` writes it), else its calibration file's K and image size, level, at
    ``camera_height`` metres."""
    drive = frames.image_path(index).parents[2]
    if (drive / DRIVE_CAMERA_FILE).is_file():
        camera = read_camera_file(drive / DRIVE_CAMERA_FILE)
        if camera.is_distorted:  # the warp between frames is a pinhole's
            raise InputError(
                f"{drive / DRIVE_CAMERA_FILE}: the lens has distortion; training takes rectified "
                "frames: undistort the drive's images and give their pinhole camera"
            )
        return camera
    calibration = frames.calibration(index)
    return Camera.from_K(calibration.K, calibration.image_size, camera_height=camera_height)


class MonoDataset(Dataset):
    """Samples of (frame - 1, frame, frame + 1) from a split, resized to (height, width).

    Args:
        entries: split lines (their neighbours must exist in the same drive; lines
            without both neighbours are dropped, and counted in ``dropped``).
        raw_root: the KITTI raw layout root (real or synthetic).
        height, width: training resolution.
        scales: the decoder's output scales (images are given at each).
        augment: colour jitter and horizontal flip (training only).
        cache: keep every resized image in memory after its first read.
        seed: augmentation randomness (per sample index, so epochs differ yet runs repeat).
        framing: "squash" (the whole image resized to the training size, Monodepth2's) or "crop"
            (the window ``roadscale predict --framing crop`` shows the network, K shifted with
            it: a camera of another aspect trains as it is predicted).
        camera_height: the height of a drive without its own camera file (for crop's
            placement of the near road).
        road: add each target's road mask (``road_02/data/<frame>.png`` beside its image; none:
            no road) as ``("road", 0)``, (1, h, w) float, and the road's unit normal in the
            camera's frame (from its drive's camera: pitch and roll; flipped with the image) as
            ``"road_normal"``, (3,).
    """

    frame_ids = (0, -1, 1)

    def __init__(
        self,
        entries: list[SplitEntry],
        raw_root: str | os.PathLike,
        height: int,
        width: int,
        scales=(0, 1, 2, 3),
        augment: bool = True,
        cache: bool = True,
        seed: int = 0,
        jitter: ColorJitterParams = ColorJitterParams(),
        framing: str = "squash",
        camera_height: float = NOMINAL_CAMERA_HEIGHT,
        road: bool = False,
    ):
        if framing not in TRAIN_FRAMINGS:
            raise InputError(f"training framing must be one of {', '.join(TRAIN_FRAMINGS)}, got {framing!r}")
        self.framing = framing
        self.camera_height = float(camera_height)
        self.road = road
        self._mountings: dict[str, tuple[float, float]] = {}
        self._views: dict[str, FramedView] = {}
        self.frames = KittiFrames(entries, raw_root=raw_root)
        self.height, self.width = int(height), int(width)
        self.scales = tuple(scales)
        self.augment = augment
        self.jitter = jitter
        self.seed = seed
        self.epoch = 0
        index = {(e.folder, e.frame, e.side): i for i, e in enumerate(entries)}
        self._neighbour_paths = []
        self.samples = []
        for i, e in enumerate(entries):
            paths = []
            for offset in self.frame_ids:
                j = index.get((e.folder, e.frame + offset, e.side))
                paths.append(self.frames.image_path(j) if j is not None else self._path_of(e, offset))
            if all(p is not None for p in paths):
                self.samples.append(i)
                self._neighbour_paths.append(paths)
        self.dropped = len(entries) - len(self.samples)
        if not self.samples:
            raise InputError("no split line has both neighbouring frames on disk: nothing to train on")
        self._cache: dict[tuple[str, int], np.ndarray] | None = {} if cache else None

    def _path_of(self, entry: SplitEntry, offset: int):
        neighbour = SplitEntry(entry.folder, entry.frame + offset, entry.side)
        try:
            return self.frames.raw.image_path(neighbour)
        except InputError:
            return None

    def __len__(self) -> int:
        return len(self.samples)

    def set_epoch(self, epoch: int) -> None:
        self.epoch = epoch

    def camera(self, i: int) -> Camera:
        """The camera of sample i's drive (``drive_camera``)."""
        return drive_camera(self.frames, self.samples[i], self.camera_height)

    def view(self, i: int) -> FramedView:
        """Sample i's ``FramedView`` at the training size (one per drive)."""
        drive = self.frames.entries[self.samples[i]].folder
        if drive not in self._views:
            self._views[drive] = Framing((self.height, self.width), self.framing).view(self.camera(i))
        return self._views[drive]

    def _image(self, path, scale: int, view=None) -> np.ndarray:
        key = (str(path), scale)
        if self._cache is not None and key in self._cache:
            return self._cache[key]
        h, w = self.height >> scale, self.width >> scale
        with Image.open(path) as im:
            if view is not None:
                if tuple(view.image_size) != im.size[::-1]:
                    raise InputError(
                        f"{path}: {im.size[0]}x{im.size[1]}, its drive's camera is "
                        f"{view.image_size[1]}x{view.image_size[0]}"
                    )
                r0, r1, c0, c1 = view.part
                im = im.crop((c0, r0, c1, r1))
            image = np.asarray(im.convert("RGB").resize((w, h), Image.LANCZOS))
        if self._cache is not None:
            self._cache[key] = image
        return image

    def K(self, i: int) -> np.ndarray:
        """(3, 3) intrinsics of sample i at the training size (of its framed window)."""
        if self.framing == "squash":
            return self.frames.calibration(self.samples[i]).K_for((self.height, self.width))
        return self.view(i).K.copy()

    def __getitem__(self, i: int) -> dict:
        rng = np.random.default_rng((self.seed, self.epoch, i))
        flip = self.augment and rng.random() < 0.5
        jitter = self.augment and rng.random() < self.jitter.probability
        paths = self._neighbour_paths[i]
        sample: dict = {}
        K = self.K(i)
        if flip:
            K = K.copy()
            K[0, 2] = (self.width - 1) - K[0, 2]
        for s in self.scales:
            Ks = K.copy()
            Ks[0, :] /= 2**s
            Ks[1, :] /= 2**s
            K4 = np.eye(4, dtype=np.float32)
            K4[:3, :3] = Ks
            sample[("K", s)] = torch.from_numpy(K4)
            sample[("inv_K", s)] = torch.from_numpy(np.linalg.inv(K4).astype(np.float32))
        view = None if self.framing == "squash" else self.view(i)
        for frame_id, path in zip(self.frame_ids, paths, strict=True):
            for s in self.scales:
                image = self._image(path, s, view)
                if flip:
                    image = image[:, ::-1]
                sample[("color", frame_id, s)] = (
                    torch.tensor(np.ascontiguousarray(image)).permute(2, 0, 1) / 255.0
                )
        factors = (1.0, 1.0, 1.0, 0.0)
        if jitter:
            j = self.jitter
            factors = (
                rng.uniform(1 - j.brightness, 1 + j.brightness),
                rng.uniform(1 - j.contrast, 1 + j.contrast),
                rng.uniform(1 - j.saturation, 1 + j.saturation),
                rng.uniform(-j.hue, j.hue),
            )
        augmented = (
            color_jitter([sample[("color", f, 0)] for f in self.frame_ids], factors) if jitter else None
        )
        for k, f in enumerate(self.frame_ids):
            sample[("color_aug", f, 0)] = augmented[k] if jitter else sample[("color", f, 0)]
        if self.road:
            sample[("road", 0)], sample["road_normal"] = self._road(i, paths[0], flip)
        sample["index"] = i
        return sample

    def _road(self, i: int, image_path, flip: bool) -> tuple[torch.Tensor, torch.Tensor]:
        """Sample i's road mask on the training grid and the road's normal (as the image is flipped)."""
        path = image_path.parents[2] / "road_02" / "data" / f"{image_path.stem}.png"
        mask = np.zeros((self.height, self.width), dtype=np.float32)
        if path.is_file():
            with Image.open(path) as im:
                mask = np.asarray(im.convert("L").resize((self.width, self.height), Image.NEAREST)) > 127
        if flip:
            mask = mask[:, ::-1]
        drive = self.frames.entries[self.samples[i]].folder
        if drive not in self._mountings:  # a drive's camera file, read once
            camera = self.camera(i)
            self._mountings[drive] = camera.pitch_deg, camera.roll_deg
        pitch, roll = self._mountings[drive]
        normal = normal_from_pitch_roll(pitch, -roll if flip else roll)
        road = torch.from_numpy(np.ascontiguousarray(mask, dtype=np.float32))[None]
        return road, torch.from_numpy(normal.astype(np.float32))
