"""Evaluation: the paper's tables, ablations and figure over a split."""

from .inputs import GroundTruthFile, MaskFolder, PredictionSource, export_ground_truth
from .report import ablation_markdown, plot_scales, table1_markdown, write_report
from .results import EvalResult, FrameResult, RowSummary
from .runner import FAILURE_POLICIES, EvalConfig, FrameInputs, evaluate_frames

__all__ = [
    "FAILURE_POLICIES",
    "EvalConfig",
    "EvalResult",
    "FrameInputs",
    "FrameResult",
    "RowSummary",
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
