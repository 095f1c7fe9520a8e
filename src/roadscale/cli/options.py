"""The command line's options, each declared once: its type, its help and its check.

An option is an ``Annotated`` type: the typer ``Option`` (help, names) and, where its value has
limits, a ``Check`` (``in_range``, ``one_of``, ``camera_height``). A verb names the option in its
signature and gives its default there (``camera: CameraFile = None``); ``common.reports_errors``
runs every declared check, in the signature's order, before the verb's body, so a bad value is one
line and exit 2 before anything is read or written (scikit-learn's parameter constraints, for a
command line). The options more than one verb takes live here; a verb's own stay in its module.
"""

from __future__ import annotations

import inspect
import typing
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated

import typer

from ..camera import FRAMINGS
from ..nominal import MOUNTING_LIMIT_DEG, NOMINAL_CAMERA_HEIGHT
from ..validation import check_choice, check_number
from .common import check_height

__all__ = [
    "Check",
    "in_range",
    "one_of",
    "declared_checks",
    "DepthModel",
    "DEVICES",
    "Device",
    "RoadSource",
    "CameraFile",
    "KittiCalib",
    "Intrinsics",
    "CameraHeight",
    "CameraHeightOverride",
    "Pitch",
    "Roll",
    "Framing",
    "VideoStart",
    "VideoEnd",
    "BagTopic",
    "CameraInfoTopic",
    "MaxDistance",
    "MaxLateral",
    "Seed",
    "RayWorkers",
    "IntervalFloor",
    "Arch",
    "Workers",
]


@dataclass(frozen=True)
class Check:
    """A check of an option's value, declared in its ``Annotated`` type.

    ``test(option, value)`` raises an ``InputError`` saying what is wrong; a value of None (the
    option not given) is not checked.
    """

    test: Callable[[str, object], object]

    def __call__(self, option: str, value) -> None:
        if value is not None:
            self.test(option, value)


def in_range(low: float | None = None, high: float | None = None, *, low_open: bool = False) -> Check:
    """A number within [low, high] (``low_open``: above low); None: no bound."""
    return Check(lambda option, value: check_number(option, value, low, high, low_open=low_open))


def one_of(choices: tuple[str, ...]) -> Check:
    """One of ``choices``."""
    return Check(lambda option, value: check_choice(option, value, tuple(choices)))


def _check_height(option: str, value) -> None:
    check_height(value)


def _option_name(name: str, info) -> str:
    declared = [d for d in (getattr(info, "param_decls", None) or ()) if str(d).startswith("--")]
    if isinstance(getattr(info, "default", None), str) and str(info.default).startswith("--"):
        declared.insert(0, info.default)  # Annotated style: the names come as the first argument
    return declared[0] if declared else "--" + name.replace("_", "-")


def declared_checks(fn) -> list[tuple[str, str, Check]]:
    """(parameter, option name, check) for each check declared in ``fn``'s signature, in order."""
    hints = typing.get_type_hints(fn, include_extras=True)
    checks = []
    for name in inspect.signature(fn).parameters:
        hint = hints.get(name)
        if typing.get_origin(hint) is not Annotated:
            continue
        extras = typing.get_args(hint)[1:]
        info = next((e for e in extras if isinstance(e, typer.models.ParameterInfo)), None)
        checks += [(name, _option_name(name, info), e) for e in extras if isinstance(e, Check)]
    return checks


#: The camera height above the road; the same check as a camera file's.
camera_height = Check(_check_height)

DepthModel = Annotated[
    str,
    typer.Option(
        help="Monodepth2-style checkpoint folder (encoder.pth, depth.pth), or the name of an official "
        "Monodepth2 release (e.g. mono_640x192: downloaded once, hash-checked, cached), or shipped "
        "(the package's own network, trained on the synthetic world: for trying things out).",
    ),
]
RoadSource = Annotated[
    str,
    typer.Option(
        help="'ground' (no network), a road model KIND:PATH[@HxW] (e.g. espnetv2:weights.pth), or "
        "espnetv2 / espnet / adas alone: their public weights, downloaded once, hash-checked, cached.",
    ),
]
#: ``--device``: where the networks run (``runs.stack.choose_device``).
DEVICES = ("auto", "cpu", "cuda")
Device = Annotated[str, typer.Option(help="auto, cpu or cuda."), one_of(DEVICES)]
CameraFile = Annotated[
    Path,
    typer.Option(
        "--camera",
        help="Camera file: roadscale YAML, OpenCV calibration YAML/XML, ROS camera_info YAML or KITTI "
        "calibration. A camera.yaml beside an input (or drive.yaml beside drive.mp4) is that input's own.",
    ),
]
KittiCalib = Annotated[
    Path,
    typer.Option(
        "--calib",
        help="KITTI calibration file (calib_cam_to_cam.txt or calib/000000.txt; default: beside a KITTI "
        "drive folder).",
    ),
]
Intrinsics = Annotated[str, typer.Option(help="fx,fy,cx,cy in pixels of the images as they are.")]
CameraHeight = Annotated[float, typer.Option(help="Camera height above the road, metres."), camera_height]
CameraHeightOverride = Annotated[
    float,
    typer.Option(
        "--camera-height",
        help="Camera height above the road, metres (default: the camera file's, else "
        f"{NOMINAL_CAMERA_HEIGHT}).",
    ),
    camera_height,
]
Pitch = Annotated[
    float,
    typer.Option(help="Mounting pitch, degrees, > 0 looks down (default: the file's, else 0)."),
    in_range(-MOUNTING_LIMIT_DEG, MOUNTING_LIMIT_DEG),
]
Roll = Annotated[
    float,
    typer.Option(help="Mounting roll, degrees, > 0 right side lower (default: the file's, else 0)."),
    in_range(-MOUNTING_LIMIT_DEG, MOUNTING_LIMIT_DEG),
]
Framing = Annotated[
    str,
    typer.Option(
        help="How an image meets the network's grid: 'focal' (resized to the network's training "
        "focal length, then cropped or padded: a narrow lens shown smaller), 'crop' (the network's "
        "aspect, horizon placed as in training), 'pad', 'squash' (the whole image resized), 'fit' (the "
        "whole image at the training focal length on a grid of its own, multiples of 32; torch "
        "backend); 'auto': focal for networks 320 or more pixels wide, crop for smaller ones.",
    ),
    one_of(FRAMINGS),
]
VideoStart = Annotated[
    float,
    typer.Option(help="Videos and bags: first second to use (from the first frame)."),
    in_range(0, None),
]
VideoEnd = Annotated[
    float,
    typer.Option(
        help="Videos and bags: stop at this second (default: the end); a live stream: after this many "
        "seconds of it."
    ),
    in_range(0, None, low_open=True),
]
BagTopic = Annotated[
    str,
    typer.Option(
        help="ROS bags: the image topic (sensor_msgs Image or CompressedImage; default: the only one)."
    ),
]
CameraInfoTopic = Annotated[
    str,
    typer.Option(
        help="ROS bags: the sensor_msgs CameraInfo topic that is the camera (default: the image topic's "
        "camera_info; --camera, --calib or --intrinsics instead of it).",
    ),
]
MaxDistance = Annotated[
    float, typer.Option(help="Flat-road window: max Z, metres."), in_range(0, 1000, low_open=True)
]
MaxLateral = Annotated[
    float, typer.Option(help="Flat-road window: max |X|, metres."), in_range(0, 1000, low_open=True)
]
Seed = Annotated[int, typer.Option(help="Seed of the robust plane fits."), in_range(0, 2**63 - 1)]
RayWorkers = Annotated[
    int, typer.Option(help="With --ray local: CPUs for Ray (default: all)."), in_range(1, 4096)
]
IntervalFloor = Annotated[
    float,
    typer.Option(
        help="The scale intervals' floor, a log-scale standard deviation (default: the depth network's "
        "measured one, else 0.056; measure yours with scripts/interval_floor.py on frames you do not "
        "evaluate).",
    ),
    in_range(0, 1),
]
Arch = Annotated[str, typer.Option(help="Insist on an architecture (default: read from the checkpoint).")]
Workers = Annotated[int, typer.Option(help="Rendering processes (0: every core)."), in_range(0, 1024)]
