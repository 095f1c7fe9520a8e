"""One inference stack for every verb: the depth network on its backend, the road source, the
framing and the interval floor, built in one place.

``StackSpec`` holds the options (names and paths only, so it pickles to a Ray worker): the depth
model, its architecture, the device and backend, the road source (parsed once into a
``RoadSpec``), the framing and the interval floor. ``build_stack(spec)`` loads everything and
returns a ``Stack``, whose ``pipeline_for(camera)`` gives the ``MetricDepthPipeline`` of one
camera (made once per camera); ``build_stack`` tells ``say`` what it chose (backend, interval
floor, framing). ``Stack.of`` wraps parts a caller already has (the demo's
loaded network and road source) behind the same object. ``predict``, ``calibrate-height`` and the
demo's video use it; a new verb that runs the network on a camera's frames uses it too.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from ..calibration.floors import DEFAULT_FLOOR, resolve_interval
from ..calibration.result import CALIBRATION_KINDS, CalibrationKind, resolve_calibration
from ..camera.framing import CROP_MAX_FOCAL_RATIO, Framing
from ..errors import InputError
from ..io.paths import files_sha256, road_spec_fingerprint
from ..nominal import NOMINAL_CAMERA_HEIGHT
from ..pipeline import MetricDepthPipeline
from ..road_sources import RoadSource, road_source_from_spec
from ..road_spec import RoadSpec, parse_road_spec

# torch imported where used: the command line starts, and the numpy core runs, without loading it.

__all__ = ["StackSpec", "Stack", "build_stack", "choose_device", "DEFAULT_CALIBRATION"]

#: What ``predict`` calibrates unless told (``--calibration``; ``calibration.resolve_calibration``).
DEFAULT_CALIBRATION = "auto"


def choose_device(name: str) -> str:
    """ "auto" -> cuda when available, else cpu; "cuda" only where a device is."""
    import torch

    if name == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    if name == "cuda" and not torch.cuda.is_available():
        raise InputError("--device cuda: no CUDA device is available here")
    return name


@dataclass(frozen=True)
class StackSpec:
    """The inference options, as the command line gives them (validated by the caller).

    Attributes:
        depth_model: a checkpoint folder, an official release's name or "shipped".
        road_source: ``ground``, ``lidar`` or ``KIND[:PATH[@HxW]]`` (``road`` is it parsed).
        arch: insist on an architecture (None: the checkpoint's).
        framing: "auto" or a ``camera.FRAMINGS`` name.
        device: "auto", "cpu" or "cuda".
        backend: "auto" or a ``networks.backends.BACKENDS`` name.
        interval_floor: the scale intervals' floor (None: the network's measured one).
        calibration: "auto" or a ``calibration.CalibrationKind`` value ("scale", "scale+shift").
    """

    depth_model: str
    road_source: str = "ground"
    arch: str | None = None
    framing: str = "auto"
    device: str = "auto"
    backend: str = "auto"
    interval_floor: float | None = None
    calibration: str = DEFAULT_CALIBRATION

    @property
    def road(self) -> RoadSpec:
        """The road source option, parsed (and checked: its weights must exist)."""
        return parse_road_spec(self.road_source)

    def settings(self) -> dict:
        """The manifest's record of the stack (``--resume`` refuses other values)."""
        from ..networks.downloads import depth_model_identity, resolve_depth_model

        identity = depth_model_identity(self.depth_model)  # a release's name and digest
        if identity is None:
            folder = resolve_depth_model(self.depth_model, fetch=False)  # a folder, or shipped
            assert folder is not None  # not a release: it exists (the caller checked)
            identity = files_sha256(Path(folder) / n for n in ("encoder.pth", "depth.pth"))
        return {
            "depth_model": identity,
            "arch": self.arch,
            "road_source": road_spec_fingerprint(self.road_source),
            "framing": self.framing,
            "device": self.device,
            "backend": self.backend,
            "interval_floor": self.interval_floor,
            "calibration": self.calibration,
        }


@dataclass
class Stack:
    """A depth network on its backend, a road source, a framing and the interval floor.

    Attributes:
        model: the ``networks.DepthModel`` (its inference on the chosen backend).
        road: the ``road_sources.RoadSource``.
        framing: the ``camera.Framing`` of the network's grid.
        interval_floor, fused_jitter: the scale intervals' floor and the sequence-level jitter.
        calibration: what the road calibrates (``CalibrationKind``).
    """

    model: Any
    road: RoadSource
    framing: Framing
    interval_floor: float
    fused_jitter: float
    calibration: CalibrationKind
    _pipelines: dict = field(default_factory=dict, repr=False)

    @classmethod
    def of(
        cls,
        model,
        road,
        framing="auto",
        interval_floor: float | None = None,
        calibration: str = DEFAULT_CALIBRATION,
    ) -> Stack:
        """A stack of parts already loaded (a network object, a road source)."""
        floor = DEFAULT_FLOOR if interval_floor is None else interval_floor
        grid = (model.height, model.width)
        framing = framing if isinstance(framing, Framing) else Framing(grid, framing)
        return cls(model, road, framing, floor, floor, resolve_calibration(calibration, model.width))

    def describe(self, camera) -> tuple[dict, str | None]:
        """How the network is shown ``camera``: the manifest's record (framing, window in the image,
        grid) and the warning line when it is far from the training camera (``camera.domain``)."""
        pipeline = self.pipeline_for(camera)
        view, gap = pipeline.view, pipeline.domain_gap
        record = {
            "framing": view.mode, "window": [view.top, view.left, view.height, view.width],
            "grid": list(view.grid), "far_from_training": list(gap.differences),
            "interval_widening": round(gap.interval_widening, 4),
            "calibration": str(self.calibration),
        }  # fmt: skip
        return record, (gap.warning(camera.name) if gap.far else None)

    def roads_found_again(self) -> int:
        """Frames whose held road calibrated badly and found their own (``--road-every auto``)."""
        return sum(pipeline.roads_found_again for pipeline in self._pipelines.values())

    def pipeline_for(self, camera):
        """The ``MetricDepthPipeline`` of ``camera`` (one per camera, made on first use)."""
        if camera not in self._pipelines:
            self._pipelines[camera] = MetricDepthPipeline(
                self.model,
                self.road,
                camera,
                self.framing,
                interval_floor=self.interval_floor,
                calibration=self.calibration,
            )
        return self._pipelines[camera]


def build_stack(spec: StackSpec, say: Callable[[str], None] = lambda text: None) -> Stack:
    """Load ``spec``'s networks on their backend (a release downloads now; ``say`` is told its licence,
    and what was chosen: the backend, the interval floor, the framing)."""
    from ..networks import load_depth_model
    from ..networks.backends import available_backends, check_backend, compile_depth_model
    from ..networks.downloads import resolve_depth_model

    road_spec = spec.road
    device = choose_device(spec.device)
    check_framing_backend(spec.framing, spec.backend)
    # ``fit`` gives each camera a grid of its own: torch runs any; an exported runtime one alone.
    runtime = check_backend("torch" if spec.framing == "fit" else spec.backend, device)
    # ESPNetv2's shape-dependent resizing defeats the ONNX exporter: OpenVINO runs it instead.
    road_runtime = (
        runtime if runtime != "onnx" else ("openvino" if "openvino" in available_backends() else "torch")
    )
    folder = resolve_depth_model(spec.depth_model, "--depth-model", fetch=True, say=say)
    assert folder is not None  # fetched, or an error said why not
    model = compile_depth_model(load_depth_model(folder, arch=spec.arch, device=device), runtime, say=say)
    road = road_source_from_spec(
        spec.road_source, NOMINAL_CAMERA_HEIGHT, device, say=say, backend=road_runtime
    )
    chosen = " (auto: the fastest installed on CPU)" if spec.backend == "auto" and device == "cpu" else ""
    road_note = f"; road model on {road_runtime}" if road_spec.kind == "espnetv2" else ""
    calibration = resolve_calibration(spec.calibration, model.width)
    floor, jitter, interval_note = resolve_interval(folder, spec.interval_floor, calibration)
    framing = Framing((model.height, model.width), spec.framing)
    notes = [f"backend: depth network on {runtime}{chosen}{road_note}", interval_note]
    if spec.framing == "auto":
        notes.append(auto_framing_note(framing))
    for note in notes:
        say(note)
    how = (
        f"auto, for a {model.width}-pixel-wide network; --calibration to choose: "
        if spec.calibration == "auto"
        else ""
    )
    say(f"calibration: {calibration} ({how}{CALIBRATION_KINDS[calibration]})")
    return Stack(model, road, framing, floor, jitter, calibration)


def check_framing_backend(framing: str, backend: str) -> None:
    """InputError for ``--framing fit`` on an exported backend (compiled for the network's grid)."""
    if framing == "fit" and backend not in ("auto", "torch"):
        raise InputError(
            f"--framing fit gives each camera a grid of its own, which --backend {backend} (compiled for "
            "the network's grid) cannot run: use --backend torch or auto"
        )


def auto_framing_note(framing) -> str:
    """What ``--framing auto`` chose, for the log."""
    wider = (
        f"; pad for a lens crop would show at over {CROP_MAX_FOCAL_RATIO:g}x the training focal length"
        if framing.mode == "crop"
        else ""
    )
    network = f"a {framing.grid[1]}-pixel-wide network"
    return f"framing: {framing.mode} (auto, for {network}{wider}; --framing to choose)"
