"""Scaling methods: the paper's road-plane calibration and the baselines it is compared with.

Every method has ``estimate(frame: Frame) -> Calibration``, so one evaluation
loop runs them all.
"""

from .baselines import FixedRoadPlane, GTMedianScale, GTSingleScale, RawScale
from .frame import Frame
from .result import CALIBRATION_KINDS, Calibration, CalibrationFailed, CalibrationKind, Reason
from .road import RoadCalibrator

__all__ = [
    "CALIBRATION_KINDS",
    "Calibration",
    "CalibrationFailed",
    "CalibrationKind",
    "FixedRoadPlane",
    "Frame",
    "GTMedianScale",
    "GTSingleScale",
    "RawScale",
    "Reason",
    "RoadCalibrator",
]
