"""Evaluation: the paper's tables, ablations and figure over a split."""

from .inputs import GroundTruthFile, MaskFolder, PredictionSource, export_ground_truth
from .report import ablation_markdown, plot_scales, table1_markdown, write_report
from .runner import FAILURE_POLICIES, EvalConfig, EvalResult, FrameInputs, evaluate_frames

__all__ = [
    "FAILURE_POLICIES",
    "EvalConfig",
    "EvalResult",
    "FrameInputs",
    "GroundTruthFile",
    "MaskFolder",
    "PredictionSource",
    "ablation_markdown",
    "evaluate_frames",
    "export_ground_truth",
    "plot_scales",
    "table1_markdown",
    "write_report",
]
