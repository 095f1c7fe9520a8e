"""Resumable runs over many inputs: the output layout, the log of finished frames, the tables."""

from .predict import PredictOutputs, discover_images, frame_names, run_predict

__all__ = ["PredictOutputs", "discover_images", "frame_names", "run_predict"]
