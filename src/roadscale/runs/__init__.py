"""Resumable runs over many inputs: the inputs as a stream of frames (``inputs``), each input's
camera (``cameras``), the output layout, the log of finished frames and the tables (``predict``)."""

from .cameras import CameraChooser
from .inputs import FrameItem, VideoSelection, discover_inputs, iter_frames
from .predict import PredictOptions, PredictOutputs, run_predict

__all__ = [
    "CameraChooser",
    "FrameItem",
    "PredictOptions",
    "PredictOutputs",
    "VideoSelection",
    "discover_inputs",
    "iter_frames",
    "run_predict",
]
