"""An evaluation's outputs: Table 1 and the ablations as Markdown and JSON, per-frame CSV, Figure 1."""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import numpy as np

from ..io import atomic_open, write_json, write_text
from ..metrics import METRIC_NAMES
from . import paper
from .results import EvalResult, RowSummary
from .rows import ROAD

# matplotlib imported where used: the command line starts, and the numpy core runs, without loading it.

__all__ = [
    "METRIC_LABELS",
    "format_number",
    "metrics_markdown",
    "table1_markdown",
    "ablation_markdown",
    "write_report",
    "plot_scales",
    "csv_text",
]

#: How tables name the metrics (Monodepth2's order).
METRIC_LABELS = {
    "abs_rel": "Abs Rel",
    "sq_rel": "Sq Rel",
    "rmse": "RMSE",
    "rmse_log": "RMSE log",
    "a1": "d<1.25",
    "a2": "d<1.25^2",
    "a3": "d<1.25^3",
}


def format_number(v) -> str:
    """Every table's number: three decimals, "n/a" for a missing value."""
    return "n/a" if v is None or (isinstance(v, float) and not math.isfinite(v)) else f"{v:.3f}"


def metrics_markdown(rows: dict[str, RowSummary], with_paper: bool = False) -> str:
    """A Markdown table of row summaries (key -> summary; a row is named by its label, else its key)."""
    header = "| row | frames | " + " | ".join(METRIC_LABELS[m] for m in METRIC_NAMES) + " |"
    lines = [header, "| --- " * (len(METRIC_NAMES) + 2) + "|"]
    for key, row in rows.items():
        used = f"{row.frames_used}/{row.frames_total}"
        cells = " | ".join(format_number(v) for v in row.errors.as_tuple())
        lines.append(f"| {row.label or key} | {used} | {cells} |")
        if with_paper and row.paper:
            lines.append(
                "| &nbsp;&nbsp;paper | 697 | " + " | ".join(format_number(v) for v in row.paper) + " |"
            )
    return "\n".join(lines)


def table1_markdown(result: EvalResult, with_paper: bool = True) -> str:
    """Table 1: ours beside the paper's numbers (the paper's on the 697-frame Eigen split)."""
    return metrics_markdown(result.rows, with_paper)


def ablation_markdown(result: EvalResult, which: str) -> str:
    """Table 3 ("distance") or Table 4 ("lateral"): Abs Rel of the road method per setting."""
    sweep = result.ablation_distance if which == "distance" else result.ablation_lateral
    published = paper.ABLATION_DISTANCE if which == "distance" else paper.ABLATION_LATERAL
    unit = "max distance (m), width 3 m" if which == "distance" else "max lateral (m), distance 30 m"
    values = list(sweep)
    lines = [
        f"| {unit} | " + " | ".join(f"{v:g}" for v in values) + " |",
        "| --- " * (len(values) + 1) + "|",
        "| Abs Rel (ours) | " + " | ".join(format_number(sweep[v].errors.abs_rel) for v in values) + " |",
        "| frames used | " + " | ".join(str(sweep[v].frames_used) for v in values) + " |",
        "| Abs Rel (paper) | " + " | ".join(format_number(published.get(v)) for v in values) + " |",
    ]
    return "\n".join(lines)


def plot_scales(result: EvalResult, path: str | Path, title: str = "") -> None:
    """Figure 1: the per-frame GT median scale along the split, with the road method's over it."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    gt = np.array([f.scales["gt_median"] for f in result.frames], dtype=float)
    ours = np.array([f.method_scale(ROAD) for f in result.frames], dtype=float)
    x = np.arange(len(gt))
    fig, ax = plt.subplots(figsize=(10, 3.6), dpi=120)
    ax.plot(x, gt, "-", color="0.35", lw=1.2, label="per-frame GT median scale (LiDAR)")
    ax.plot(x, ours, "o", ms=3.2, color="tab:red", label="road plane scale (ours, no LiDAR)")
    failed = ~np.isfinite(ours)
    if failed.any():
        ax.plot(x[failed], gt[failed], "x", color="tab:blue", ms=5, label="road method failed")
    if math.isfinite(result.gt_single_test_scale):
        ax.axhline(
            result.gt_single_test_scale,
            color="tab:green",
            ls="--",
            lw=1,
            label=f"GT single scale (test set) {result.gt_single_test_scale:.2f}",
        )
    # Sequence boundaries.
    for i in range(1, len(result.sequences)):
        if result.sequences[i] != result.sequences[i - 1]:
            ax.axvline(i - 0.5, color="0.85", lw=0.8, zorder=0)
    ax.set_xlabel("frame (split order)")
    ax.set_ylabel("scale (metres per network unit)")
    ax.set_title(title or "Per-frame scale along the split")
    ax.legend(fontsize=8, loc="best")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png")
    plt.close(fig)
    with atomic_open(path, "wb") as f:
        f.write(buffer.getvalue())


def csv_text(rows: list[dict]) -> str:
    """CSV of dicts with the first one's keys as the header; NaN becomes an empty cell."""
    buffer = io.StringIO()
    fields = list(rows[0]) if rows else []
    writer = csv.DictWriter(buffer, fieldnames=fields, lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow(
            {k: ("" if isinstance(v, float) and not math.isfinite(v) else v) for k, v in row.items()}
        )
    return buffer.getvalue()


def result_dict(result: EvalResult) -> dict:
    return {
        "config": {k: getattr(result.config, k) for k in result.config.__dataclass_fields__},
        "frames": len(result.names),
        "table1": {key: {**row.as_dict(), "paper": row.paper} for key, row in result.rows.items()},
        "ablation_distance": {str(k): v.as_dict() for k, v in result.ablation_distance.items()},
        "ablation_lateral": {str(k): v.as_dict() for k, v in result.ablation_lateral.items()},
        "road_failures": result.failures,
        "gt_single_test_scale": result.gt_single_test_scale,
    }


def markdown_report(result: EvalResult, figure_name: str | None = "figure1.png") -> str:
    n_fail = sum(result.failures.values())
    fail_text = (
        ", ".join(f"{k}: {v}" for k, v in sorted(result.failures.items())) if result.failures else "none"
    )
    parts = [
        "# roadscale evaluation",
        "",
        f"{len(result.names)} frames; camera height {result.config.camera_height} m; window "
        f"|X| < {result.config.max_lateral} m, Z < {result.config.max_distance} m; plane fit "
        f"{result.config.fit_method}; failure policy `{result.config.on_failure}`.",
        "",
        f"Road method failures: {n_fail} ({fail_text}). GT single scale of the test set: "
        f"{format_number(result.gt_single_test_scale)}.",
        "",
        "## Table 1",
        "",
        table1_markdown(result),
        "",
        "## Table 3: max distance",
        "",
        ablation_markdown(result, "distance"),
        "",
        "## Table 4: max lateral distance",
        "",
        ablation_markdown(result, "lateral"),
        "",
    ]
    if figure_name:
        parts += ["## Figure 1", "", f"![per-frame scale]({figure_name})", ""]
    return "\n".join(parts)


def write_report(result: EvalResult, out_dir: str | Path, title: str = "") -> dict[str, Path]:
    """Write results.json, results.md, per_frame.csv and figure1.png into ``out_dir``."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = {
        "json": out_dir / "results.json",
        "markdown": out_dir / "results.md",
        "csv": out_dir / "per_frame.csv",
        "figure": out_dir / "figure1.png",
    }
    write_json(paths["json"], result_dict(result))
    write_text(paths["csv"], csv_text(result.per_frame_rows()))
    plot_scales(result, paths["figure"], title)
    write_text(paths["markdown"], markdown_report(result))
    return paths
