"""The demo's report: Markdown beside its PNGs, and one self-contained HTML page (figures inlined).

Both are built from the same table, facts and figures. The HTML page marks,
once loaded, how many of its images decoded (``<body data-images-loaded="3/3">``),
which is what ``scripts/check_report_html.py`` reads back from a headless browser.
"""

from __future__ import annotations

import base64
import html
from pathlib import Path

from ..evaluation.report import METRIC_LABELS, csv_text, format_number, metrics_markdown
from ..evaluation.results import RowSummary
from ..io import write_text
from ..metrics import METRIC_NAMES

__all__ = ["write_reports", "table_markdown"]

_FIGURES = (
    (
        "scale",
        "Per-frame scale",
        "The road method's scale on every frame against the true scale (the per-frame GT median, which "
        "needs LiDAR); below, each frame's Abs Rel.",
    ),
    (
        "qualitative",
        "One frame",
        "Input, raw network output, the three ways of scaling it, and the ground truth, in one colour "
        "scale (metres).",
    ),
    (
        "road_plane_3d",
        "The road plane in 3D",
        "The same frame's road points in the flat-road window, back-projected with our scale, and the "
        "plane fitted to them (the true road plane as a wireframe, where known).",
    ),
)


def table_markdown(rows: dict[str, RowSummary]) -> str:
    return metrics_markdown(rows)


def _facts_lines(facts: dict) -> list[str]:
    card = facts.get("model_card") or {}
    lines = [
        f"- Data: {facts['description']}.",
        f"- Depth network: {facts['model']}"
        + (
            f" ({card['architecture']}, {card['height']}x{card['width']}, trained from scratch by "
            f"`roadscale train` for {card['training_minutes']} min, {card['step']} steps; "
            "see docs/training.md)"
            if card
            else ""
        )
        + ".",
        f"- Road: ours from the {facts['road_source']}, "
        f"the oracle row from the {facts['oracle_road_source']}.",
        f"- Camera height {facts['camera_height']} m; window |X| < {facts['window']['max_lateral']} m, "
        f"Z < {facts['window']['max_distance']} m; Least Median of Squares plane fit.",
        f"- Single GT scale of the sequence: {format_number(facts['single_scale'])}.",
    ]
    fails = facts["road_failures"]
    for key, name in (("method", "our row"), ("oracle", "the oracle row")):
        if fails[key]:
            text = ", ".join(f"{k} {v}" for k, v in sorted(fails[key].items()))
            lines.append(f"- Frames without a scale in {name} (excluded from it): {text}.")
    timing = ", ".join(f"{k} {v:.1f} s" for k, v in facts["seconds"].items())
    lines.append(f"- Time: {timing}.")
    return lines


_VIDEO_TITLE = "The drive as a video: metric depth from predict"
_VIDEO_CAPTION = (
    "The rendered drive written as an MP4 (data/drive.mp4, its camera in data/drive.yaml) and run "
    "through `roadscale predict` with the ground detector: each frame's input above its metric depth "
    "(colours fixed in metres, the bar on the right), with the frame's scale, pitch and roll. "
    "Frames without a scale show their relative depth in grey."
)


def _markdown(rows, facts, figure_names, video: bool = False) -> str:
    parts = [
        "# roadscale demo: metric depth from the road plane",
        "",
        "Abs Rel and the other errors of one depth network's output under each way of choosing its "
        "scale (the paper's Table 1). Rows (b) and the GT median need LiDAR; (c) and ours do not.",
        "",
        *_facts_lines(facts),
        "",
        "## Table 1",
        "",
        table_markdown(rows),
        "",
    ]
    for key, title, caption in _FIGURES:
        if key in figure_names:
            parts += [f"## {title}", "", caption, "", f"![{title}]({figure_names[key]})", ""]
    if video:
        parts += [f"## {_VIDEO_TITLE}", "", _VIDEO_CAPTION, "", "[depth_video.mp4](depth_video.mp4)", ""]
    parts += [
        "Every frame's scales and errors: [per_frame.csv](per_frame.csv); Table 1 and the run's "
        "facts: [results.json](results.json).",
        "",
    ]
    return "\n".join(parts)


_CSS = """
body { font-family: system-ui, -apple-system, 'Segoe UI', sans-serif; margin: 2em auto; max-width: 1150px;
       padding: 0 1em; color: #1d1d1f; line-height: 1.45; }
h1 { font-size: 1.6em; } h2 { font-size: 1.25em; margin-top: 1.6em; }
table { border-collapse: collapse; font-size: 0.9em; }
th, td { border-bottom: 1px solid #ddd; padding: 0.3em 0.7em; text-align: right; }
th:first-child, td:first-child { text-align: left; }
tr.ours td { font-weight: 600; background: #fff4e5; }
img, video { max-width: 100%; border: 1px solid #eee; }
.caption { color: #555; font-size: 0.92em; }
footer { color: #888; font-size: 0.8em; margin-top: 2em; }
"""

_SCRIPT = """
window.addEventListener('load', function () {
  var images = Array.prototype.slice.call(document.images);
  var ok = images.filter(function (im) { return im.complete && im.naturalWidth > 0; }).length;
  document.body.setAttribute('data-images-loaded', ok + '/' + images.length);
  document.getElementById('load-status').textContent = ok + ' of ' + images.length + ' figures loaded';
});
"""


def _html(rows, facts, pngs: dict[str, bytes], video: bytes | None = None) -> str:
    e = html.escape
    head = "<tr><th>row</th><th>frames</th>" + "".join(
        f"<th>{e(METRIC_LABELS[m])}</th>" for m in METRIC_NAMES
    )
    body = []
    for key, row in rows.items():
        cls = ' class="ours"' if key == "road" else ""
        cells = "".join(f"<td>{format_number(v)}</td>" for v in row.errors.as_tuple())
        body.append(
            f"<tr{cls}><td>{e(row.label)}</td><td>{row.frames_used}/{row.frames_total}</td>{cells}</tr>"
        )
    facts_html = "".join(f"<li>{e(line[2:])}</li>" for line in _facts_lines(facts))
    figures_html = []
    for key, title, caption in _FIGURES:
        if key in pngs:
            data = base64.b64encode(pngs[key]).decode("ascii")
            figures_html.append(
                f'<h2>{e(title)}</h2><p class="caption">{e(caption)}</p>'
                f'<img alt="{e(title)}" src="data:image/png;base64,{data}">'
            )
    if video is not None:
        data = base64.b64encode(video).decode("ascii")
        figures_html.append(
            f'<h2>{e(_VIDEO_TITLE)}</h2><p class="caption">{e(_VIDEO_CAPTION)}</p>'
            f'<video controls loop muted playsinline src="data:video/mp4;base64,{data}"></video>'
        )
    return (
        '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
        '<meta name="viewport" content="width=device-width, initial-scale=1">'
        f"<title>roadscale demo</title><style>{_CSS}</style></head><body>"
        "<h1>roadscale demo: metric depth from the road plane</h1>"
        "<p>Abs Rel and the other errors of one depth network's output under each way of choosing its "
        "scale (the paper's Table 1). Rows (b) and the GT median need LiDAR; (c) and ours do not.</p>"
        f"<ul>{facts_html}</ul><h2>Table 1</h2><table><thead>{head}</tr></thead><tbody>{''.join(body)}"
        f"</tbody></table>{''.join(figures_html)}"
        '<footer><span id="load-status"></span> &middot; every frame\'s numbers: per_frame.csv and '
        f"results.json beside this page.</footer><script>{_SCRIPT}</script></body></html>\n"
    )


def write_reports(
    out: Path,
    rows: dict,
    per_frame: list[dict],
    facts: dict,
    pngs: dict[str, bytes],
    video: bytes | None = None,
) -> dict:
    """Write report.md, report.html and per_frame.csv into ``out``; the figures' PNGs (and the depth
    video, ``depth_video.mp4``, whose bytes ``video`` are) are already there."""
    paths = {"markdown": out / "report.md", "html": out / "report.html", "csv": out / "per_frame.csv"}
    write_text(paths["csv"], csv_text(per_frame))
    write_text(paths["markdown"], _markdown(rows, facts, {k: f"{k}.png" for k in pngs}, video is not None))
    write_text(paths["html"], _html(rows, facts, pngs, video))
    return paths
