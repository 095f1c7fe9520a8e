"""roadscale: metric depth from a self-supervised monocular depth network.

Fit a plane to the road in the network's relative depth and set the scale so
that the plane lies at the known camera height (McCraith, Neumann, Vedaldi:
"Calibrating Self-supervised Monocular Depth Estimation").

The numpy core (geometry, plane fitting, calibration, metrics) imports no
deep-learning framework. One job a module:

- ``errors``: the error classes; ``validation``: declared parameter checks
- ``geometry``: intrinsics, back-projection, the flat-road window, pitch and roll
- ``plane``: robust plane fitting; ``calibration``: the road method, baselines, DNet, intervals
- ``temporal``: sequence-level scale (``ScaleTracker``, ``smooth_scales``)
- ``road_spec`` / ``road_sources``: the road-source option and the one road-source protocol
- ``metrics``: Monodepth2's metrics; ``evaluation``: declared rows, the one-pass loop, reports
- ``kitti``: KITTI files; ``synth``: the synthetic world; ``networks``: the torch networks
- ``pipeline``: one camera's image -> metric depth; ``stream``: frame in, metres out
  (``MetricDepthStream``, imported on first use: it needs torch); ``runs``: resumable runs
- ``io``: atomic files, decoding, output checks, locked run folders; ``cli``: the command line
"""

from . import geometry, metrics
from .calibration import (
    Calibration,
    CalibrationFailed,
    FixedRoadPlane,
    Frame,
    GTMedianScale,
    GTSingleScale,
    RawScale,
    Reason,
    RoadCalibrator,
)
from .errors import CheckpointError, InputError, OutputError, RoadscaleError
from .geometry import RoadWindow
from .plane import DegenerateFitError, PlaneFit, fit_plane
from .temporal import ScaleTracker, smooth_scales

# torch imported where used: the command line starts, and the numpy core runs, without loading it.

__version__ = "0.1.0"


def __getattr__(name: str):
    # ``roadscale.MetricDepthStream`` loads torch only when asked for: the core stays torch-free.
    if name in ("MetricDepthStream", "StreamFrame"):
        from . import stream

        return getattr(stream, name)
    raise AttributeError(f"module 'roadscale' has no attribute {name!r}")


__all__ = [
    "CheckpointError",
    "InputError",
    "OutputError",
    "RoadWindow",
    "RoadscaleError",
    "ScaleTracker",
    "smooth_scales",
    "Calibration",
    "CalibrationFailed",
    "DegenerateFitError",
    "FixedRoadPlane",
    "Frame",
    "GTMedianScale",
    "GTSingleScale",
    "PlaneFit",
    "RawScale",
    "Reason",
    "RoadCalibrator",
    "fit_plane",
    "geometry",
    "metrics",
    "__version__",
]
