"""Road segmenters: a pretrained network's road class as a boolean mask at the image's size.

Every segmenter has ``road_mask(image) -> (H, W) bool`` for an (H, W, 3) uint8
RGB image, and runs at its own input resolution (an option, with a measured
default). ``load_road_model("espnetv2:PATH")`` builds one from a spec string.
"""

from __future__ import annotations

import json
import os
import pickle
import warnings
from pathlib import Path

import numpy as np
import torch
from PIL import Image

from ...errors import InputError
from ...imaging import resize_nearest
from ...road_spec import ROAD_MODEL_KINDS, parse_road_spec
from ..backends import BackendNetwork
from ..checkpoint import check_state_dict, load_state_dict_file
from ..weights import fetch_road_weights
from .espnet import ESPNet
from .espnetv2 import ESPNetv2Segmentation

# OpenVINO, transformers (optional extras) imported where used: a plain install runs without them.

__all__ = [
    "AdasRoad",
    "CITYSCAPES_ROAD",
    "ESPNetRoad",
    "ESPNetv2Road",
    "ROAD_MODEL_KINDS",
    "SegFormerRoad",
    "load_road_model",
]

CITYSCAPES_ROAD = 0
_IMAGENET_MEAN = np.array([0.485, 0.456, 0.406], dtype=np.float32)
_IMAGENET_STD = np.array([0.229, 0.224, 0.225], dtype=np.float32)


def _check_size(size: tuple[int, int], multiple: int, name: str) -> tuple[int, int]:
    h, w = (int(v) for v in size)
    if h <= 0 or w <= 0 or h % multiple or w % multiple:
        raise InputError(f"{name} input size must be positive multiples of {multiple}, got {h}x{w}")
    return h, w


def _check_image(image: np.ndarray) -> np.ndarray:
    image = np.asarray(image)
    if image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
        raise InputError(f"expected an (H, W, 3) uint8 RGB image, got {image.dtype} {image.shape}")
    return image


class ESPNetv2Road:
    """ESPNetv2 s=2.0 trained on Cityscapes (EdgeNets), road = class 0.

    Preprocessing as EdgeNets: bilinear resize to the input size, RGB / 255,
    ImageNet mean and std. Default input 256x896 (H x W): on the shared KITTI
    frames it labels 92% of the LiDAR road pixels in the window as road with
    at most 2.1% false road on any frame, and is the fastest setting that does.
    """

    name = "espnetv2"

    def __init__(
        self,
        weights: str | os.PathLike,
        input_size: tuple[int, int] = (256, 896),
        device="cpu",
        backend: str = "torch",
    ):
        self.input_size = _check_size(input_size, 16, "ESPNetv2")
        state = load_state_dict_file(weights)
        self.model = ESPNetv2Segmentation(s=2.0, classes=20)
        self.model.load_state_dict(check_state_dict(state, self.model, weights))
        self.model.to(device).eval()
        self.device = device
        example = torch.zeros(1, 3, *self.input_size, device=device)
        self._net = BackendNetwork(self.model, example, backend, tag="espnetv2")
        self.backend = self._net.backend

    def logits(self, image: np.ndarray) -> torch.Tensor:
        """(20, h, w) class scores at the network's input size."""
        image = _check_image(image)
        h, w = self.input_size
        resized = np.asarray(Image.fromarray(image).resize((w, h), Image.BILINEAR), dtype=np.float32)
        x = (resized / 255.0 - _IMAGENET_MEAN) / _IMAGENET_STD
        x = torch.from_numpy(x.transpose(2, 0, 1).copy())[None].to(self.device)
        return self._net(x)[0]

    def labels(self, image: np.ndarray) -> np.ndarray:
        """(H, W) Cityscapes train ids at the image's size (nearest from the network's size)."""
        labels = self.logits(image).argmax(0).cpu().numpy().astype(np.uint8)
        return resize_nearest(labels, np.asarray(image).shape[:2])

    def road_mask(self, image: np.ndarray) -> np.ndarray:
        return self.labels(image) == CITYSCAPES_ROAD


class ESPNetRoad:
    """The original ESPNet (p = 2, q = 8) trained on Cityscapes, road = class 0.

    Preprocessing as the ESPNet repository: BGR, minus its mean, over its
    std, bilinear resize, / 255. oneDNN is switched off for its forward: its
    dilated convolutions are several times slower there on this CPU (logits
    change by at most 2e-3). Default input 624x2048: the only size at which it
    finds most of the KITTI road (see docs/networks.md), at a price in time.
    """

    name = "espnet"
    _MEAN = np.array([72.3923111, 82.90893555, 73.15840149], dtype=np.float32)
    _STD = np.array([45.3192215, 46.15289307, 44.91483307], dtype=np.float32)

    def __init__(self, weights, input_size: tuple[int, int] = (624, 2048), device="cpu"):
        self.input_size = _check_size(input_size, 8, "ESPNet")
        state = load_state_dict_file(weights)
        self.model = ESPNet(classes=20, p=2, q=8)
        self.model.load_state_dict(check_state_dict(state, self.model, weights), strict=False)
        self.model.to(device).eval()
        self.device = device

    def road_mask(self, image: np.ndarray) -> np.ndarray:
        image = _check_image(image)
        bgr = (image[..., ::-1].astype(np.float32) - self._MEAN) / self._STD
        x = torch.from_numpy(bgr.transpose(2, 0, 1).copy())[None]
        x = torch.nn.functional.interpolate(x, size=self.input_size, mode="bilinear", align_corners=False)
        x = (x / 255.0).to(self.device)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # torch warns about TF32 when flags are set
            with torch.no_grad(), torch.backends.mkldnn.flags(enabled=False):
                labels = self.model(x)[0].argmax(0).cpu().numpy().astype(np.uint8)
        return resize_nearest(labels, image.shape[:2]) == CITYSCAPES_ROAD


def first_argmax(scores: np.ndarray) -> np.ndarray:
    """(C, H, W) finite scores -> (H, W) uint8 ``scores.argmax(0)`` (the first of equal maxima).

    One pass per class over contiguous planes: twice as fast as NumPy's argmax over the strided
    class axis for a few classes (3 against 6 ms for adas's 4 x 256 x 896).
    """
    best = scores[0].copy()
    labels = np.zeros(best.shape, dtype=np.uint8)
    for k in range(1, scores.shape[0]):
        higher = scores[k] > best  # strictly: an equal later class does not win, as in argmax
        labels[higher] = k
        np.maximum(best, scores[k], out=best)
    return labels


class AdasRoad:
    """Intel's road-segmentation-adas-0001 (OpenVINO IR): background, road, curb, marking.

    Needs the ``openvino`` runtime (``pip install 'roadscale[openvino]'``).
    Input BGR 0-255, NCHW, no normalisation, sides multiples of 64; run at f32
    precision (this CPU's default would be bf16, off by up to 0.16). Road and
    marking pixels are road. Default input 256x896.
    """

    name = "adas"
    ROAD_CLASSES = (1, 3)

    def __init__(self, xml_path, input_size: tuple[int, int] = (256, 896), device="CPU", threads: int = 0):
        try:
            import openvino as ov
        except ImportError:
            raise InputError(
                "the adas road model needs OpenVINO: pip install 'roadscale[openvino]'"
            ) from None
        self.input_size = _check_size(input_size, 64, "road-segmentation-adas-0001")
        xml_path = Path(xml_path)
        if not xml_path.with_suffix(".bin").is_file():
            raise InputError(f"{xml_path.with_suffix('.bin')}: the IR's weights file is missing")
        core = ov.Core()
        try:
            model = core.read_model(str(xml_path))
        except RuntimeError as exc:
            raise InputError(
                f"{xml_path}: not a readable OpenVINO IR ({str(exc).splitlines()[0][:120]})"
            ) from None
        model.reshape({model.inputs[0].get_any_name(): [1, 3, *self.input_size]})
        config = {"INFERENCE_PRECISION_HINT": "f32"}
        if threads:
            config["INFERENCE_NUM_THREADS"] = threads
        self.compiled = core.compile_model(model, "CPU", config)

    def road_mask(self, image: np.ndarray) -> np.ndarray:
        image = _check_image(image)
        h, w = self.input_size
        resized = np.asarray(Image.fromarray(image).resize((w, h), Image.BILINEAR))
        x = resized[..., ::-1].transpose(2, 0, 1)[None].astype(np.float32)
        scores = self.compiled([x])[self.compiled.outputs[0]][0]
        return resize_nearest(np.isin(first_argmax(scores), self.ROAD_CLASSES), image.shape[:2])


class SegFormerRoad:
    """A Hugging Face SegFormer checkpoint from a local folder; the road class found by name.

    Needs ``transformers`` (``pip install 'roadscale[segformer]'``). The class
    whose ``id2label`` name is "road" (first comma-separated word, any case:
    Cityscapes' "road", ADE20K's "road, route") is road. Preprocessing from the
    folder's ``preprocessor_config.json`` when present (else 512x512, ImageNet
    mean and std); logits are upsampled bilinearly to the image's size.
    """

    name = "segformer"

    def __init__(self, folder, input_size: tuple[int, int] | None = None, device="cpu"):
        try:
            from transformers import SegformerForSemanticSegmentation
        except ImportError:
            raise InputError(
                "the segformer road model needs transformers: pip install 'roadscale[segformer]'"
            ) from None
        folder = Path(folder)
        if not (folder / "config.json").is_file():
            raise InputError(f"{folder}: not a Hugging Face model folder (no config.json)")
        try:
            self.model = SegformerForSemanticSegmentation.from_pretrained(str(folder), local_files_only=True)
        except pickle.UnpicklingError:
            # torch.load(weights_only=True) refuses a pickle that builds anything but tensors: a
            # payload, or a damaged file; nothing of it was executed.
            raise InputError(
                f"{folder}: its weights are not a plain tensor file (a pickle that would run code, or a "
                "damaged file), so they were not loaded; give a folder saved with save_pretrained "
                "(model.safetensors)"
            ) from None
        except (OSError, ValueError, KeyError, RuntimeError) as exc:
            reason = " ".join(str(exc).split())[:160]
            raise InputError(f"{folder}: transformers cannot load this SegFormer folder ({reason})") from None
        self.model.to(device).eval()
        self.device = device
        labels = {int(k): str(v) for k, v in self.model.config.id2label.items()}
        road = [k for k, v in labels.items() if v.split(",")[0].strip().lower() == "road"]
        if not road:
            raise InputError(
                f"{folder}: no class named 'road' in id2label ({', '.join(list(labels.values())[:8])}...)"
            )
        self.road_class = road[0]
        mean, std, size = _IMAGENET_MEAN, _IMAGENET_STD, (512, 512)
        pre = folder / "preprocessor_config.json"
        if pre.is_file():
            cfg = json.loads(pre.read_text())
            mean = np.asarray(cfg.get("image_mean", mean), dtype=np.float32)
            std = np.asarray(cfg.get("image_std", std), dtype=np.float32)
            s = cfg.get("size", {})
            if isinstance(s, dict) and "height" in s:
                size = (int(s["height"]), int(s["width"]))
        self.mean, self.std = mean, std
        self.input_size = tuple(input_size) if input_size else size

    def road_mask(self, image: np.ndarray) -> np.ndarray:
        image = _check_image(image)
        h, w = self.input_size
        resized = np.asarray(Image.fromarray(image).resize((w, h), Image.BILINEAR), dtype=np.float32)
        x = torch.from_numpy(((resized / 255.0 - self.mean) / self.std).transpose(2, 0, 1).copy())[None]
        with torch.no_grad():
            logits = self.model(pixel_values=x.to(self.device)).logits
            logits = torch.nn.functional.interpolate(
                logits, size=image.shape[:2], mode="bilinear", align_corners=False
            )
        return (logits[0].argmax(0) == self.road_class).cpu().numpy()


def load_road_model(spec: str, device: str = "cpu", say=None, backend: str = "torch"):
    """A road segmenter from ``KIND:PATH[@HxW]``, e.g. ``espnetv2:weights.pth@256x896``, or a bare
    ``espnetv2`` / ``espnet`` / ``adas`` (the pinned public weights, downloaded once; ``say`` is told
    their licence when they are)."""
    parsed = parse_road_spec(spec, "road model", allow=())
    kwargs = {"input_size": parsed.input_size} if parsed.input_size else {}
    path = parsed.path if parsed.path is not None else fetch_road_weights(parsed.kind, say=say)
    if parsed.kind == "espnetv2":
        return ESPNetv2Road(path, device=device, backend=backend, **kwargs)
    if parsed.kind == "espnet":
        return ESPNetRoad(path, device=device, **kwargs)
    if parsed.kind == "adas":
        return AdasRoad(path, **kwargs)
    return SegFormerRoad(path, device=device, **kwargs)
