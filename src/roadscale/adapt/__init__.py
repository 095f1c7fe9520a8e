"""Adaptation: a depth network fine-tuned on the user's own drives (``roadscale adapt``).

``frames`` turns drives into training samples as ``predict`` frames them; ``run`` fine-tunes with
the training recipe (``roadscale.training``) and writes the adapted checkpoint folder.
"""

from .frames import MIN_MOTION, TrainingFrames, prepare_frames, still_difference
from .run import RECORD, AdaptResult, AdaptSpec, has_pose_network, run_adapt

__all__ = [
    "MIN_MOTION",
    "RECORD",
    "AdaptResult",
    "AdaptSpec",
    "TrainingFrames",
    "has_pose_network",
    "prepare_frames",
    "run_adapt",
    "still_difference",
]
