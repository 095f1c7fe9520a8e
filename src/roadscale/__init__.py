"""roadscale: metric depth from a self-supervised monocular depth network.

Fit a plane to the road in the network's relative depth and set the scale so
that the plane lies at the known camera height (McCraith, Neumann, Vedaldi:
"Calibrating Self-supervised Monocular Depth Estimation").

The numpy core (geometry, plane fitting, calibration, metrics) imports no
deep-learning framework.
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
from .plane import DegenerateFitError, PlaneFit, fit_plane

__version__ = "0.1.0"

__all__ = [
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
