"""The road-source option every verb reads: ``ground``, ``lidar`` or ``KIND:PATH[@HxW]``.

Parsing and checking it needs no framework, so a command can refuse a bad
option before any model loads.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from .errors import InputError

__all__ = [
    "RoadSpec",
    "parse_road_spec",
    "ROAD_MODEL_KINDS",
    "BUILTIN_ROAD_SOURCES",
    "DOWNLOADABLE_ROAD_MODELS",
    "AUTO_ROAD_EVERY",
    "RoadEvery",
    "parse_road_every",
]

#: Road segmentation networks (``KIND:PATH``).
ROAD_MODEL_KINDS = ("espnetv2", "espnet", "adas", "segformer")
#: Road sources with no weights: the segmentation-free detector, the LiDAR oracle.
BUILTIN_ROAD_SOURCES = ("ground", "lidar")
#: Road models whose public weights are pinned (``networks.weights``): the bare KIND downloads them.
DOWNLOADABLE_ROAD_MODELS = ("espnetv2", "espnet", "adas")


#: ``--road-every auto`` by road source: the smallest N that brings the road's cost a frame to about
#: a quarter of the depth network's or less, from the costs benchmarks/chain.py measured on a 2-core
#: CPU (RT-MonoDepth-S 37-39 ms on OpenVINO; adas 28-33 ms: 4; ESPNetv2 about 200 ms: 8, the most
#: measured, where the scale stayed within 2% of every frame's). The ground detector costs a few ms
#: and its mask follows the depth (every 4th frame moved the scale 0.6% on the median frame): 1.
#: SegFormer, not measured here, is taken as ESPNetv2.
AUTO_ROAD_EVERY = {"ground": 1, "lidar": 1, "adas": 4, "espnetv2": 8, "espnet": 8, "segformer": 8}


@dataclass(frozen=True)
class RoadEvery:
    """How often a sequence's road source runs (``--road-every``): every ``n``th frame; ``auto``:
    ``n`` from ``AUTO_ROAD_EVERY``, and a frame whose held road calibrates badly has its road found
    again (``pipeline.STALE_INLIER_SHARE``)."""

    n: int = 1
    auto: bool = False


def parse_road_every(text: str | int, road: RoadSpec, option: str = "--road-every") -> RoadEvery:
    """``N`` (1-1000) or ``auto`` for the road source ``road``."""
    if str(text).strip().lower() == "auto":
        return RoadEvery(AUTO_ROAD_EVERY[road.kind], auto=True)
    try:
        n = int(str(text))
    except ValueError:
        n = 0
    if not 1 <= n <= 1000:
        raise InputError(f"{option} must be a whole number of frames from 1 to 1000, or auto; got {text!r}")
    return RoadEvery(n)


@dataclass(frozen=True)
class RoadSpec:
    """A parsed road-source option.

    Attributes:
        kind: "ground", "lidar" or a road model kind.
        path: the weights (file or folder) of a road model, else None (for a bare downloadable
            KIND: the pinned public weights, fetched into the cache when the model loads).
        input_size: (H, W) the road model runs at, or None for its default.
    """

    kind: str
    path: Path | None = None
    input_size: tuple[int, int] | None = None


def parse_road_spec(
    spec: str, option: str = "--road-source", allow: tuple[str, ...] = BUILTIN_ROAD_SOURCES
) -> RoadSpec:
    """Parse and check ``spec`` (the weights must exist; nothing is loaded).

    Args:
        spec: ``ground``, ``lidar``, ``KIND:PATH[@HxW]``, or a bare ``KIND`` of
            ``DOWNLOADABLE_ROAD_MODELS`` (its pinned public weights).
        option: the option's name, for messages.
        allow: which weight-free sources this verb accepts.
    """
    downloads = "/".join(DOWNLOADABLE_ROAD_MODELS) + " alone (downloads the public weights)"
    models = "KIND:PATH[@HxW] with KIND one of " + "/".join(ROAD_MODEL_KINDS)
    choices = ", ".join([*allow, models, downloads])
    if spec in allow:
        return RoadSpec(spec)
    if spec in DOWNLOADABLE_ROAD_MODELS:
        return RoadSpec(spec)
    kind, sep, rest = spec.partition(":")
    if not sep or kind not in ROAD_MODEL_KINDS or not rest:
        raise InputError(f"{option} must be {choices}; got {spec!r}")
    path_text, _, size_text = rest.partition("@")
    size: tuple[int, int] | None = None
    if size_text:
        try:
            sides = [int(v) for v in size_text.lower().split("x")]
        except ValueError:
            sides = []
        if len(sides) != 2 or min(sides) < 16 or max(sides) > 8192:
            raise InputError(
                f"{option}: the input size after '@' must be HxW such as 256x896, got {size_text!r}"
            )
        size = (sides[0], sides[1])
    path = Path(path_text)
    if not path.exists():
        raise InputError(f"{option} {spec}: {path}: road model weights not found")
    return RoadSpec(kind, path, size)
