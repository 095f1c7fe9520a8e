"""Per-frame against sequence-level scale, and the coverage of the 90% intervals, from `evaluate` outputs.

    python scripts/sequence_scale_report.py OUT [OUT ...]

Each OUT is a `roadscale evaluate` output folder (per_frame.csv, results.json). For each
sequence: the median |scale / GT-median scale - 1| of the per-frame road scale and of the
offline fusion, their Abs Rel (from results.json for the whole folder), frames filled, and
how often the 90% interval holds the GT-median scale, with its median relative width.
"""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

import numpy as np


def _f(text: str) -> float:
    return float(text) if text not in ("", None) else float("nan")


def report(folder: Path) -> None:
    rows = list(csv.DictReader(open(folder / "per_frame.csv")))
    table = json.loads((folder / "results.json").read_text())["table1"]
    print(f"\n{folder}: Abs Rel per-frame road {table['road']['abs_rel']:.4f} "
          f"({table['road']['frames_used']}/{table['road']['frames_total']}), sequence "
          f"{table['road_sequence']['abs_rel']:.4f} ({table['road_sequence']['frames_used']}), online "
          f"{table['road_online']['abs_rel']:.4f} ({table['road_online']['frames_used']}), "
          f"GT median {table['gt_median']['abs_rel']:.4f}")  # fmt: skip
    print(
        "| sequence | frames | road ok | filled | median err per-frame | median err fused | "
        "coverage per-frame | width per-frame | coverage fused | width fused |"
    )
    print("| --- " * 10 + "|")
    by_seq: dict[str, list[dict]] = {}
    for r in rows:
        by_seq.setdefault(r["sequence"], []).append(r)
    for seq, items in by_seq.items():
        gt = np.array([_f(r["gt_median_scale"]) for r in items])
        ok = np.array([r["road_ok"] == "True" for r in items])
        s = np.array([_f(r["road_scale"]) for r in items])
        lo, hi = (
            np.array([_f(r["road_scale_low"]) for r in items]),
            np.array([_f(r["road_scale_high"]) for r in items]),
        )
        fs = np.array([_f(r["road_sequence_scale"]) for r in items])
        flo = np.array([_f(r["road_sequence_scale_low"]) for r in items])
        fhi = np.array([_f(r["road_sequence_scale_high"]) for r in items])
        filled = sum(r["road_sequence_flag"] == "filled" for r in items)
        err = np.median(np.abs(s[ok] / gt[ok] - 1)) if ok.any() else float("nan")
        ferr = np.median(np.abs(fs / gt - 1))
        has = ok & np.isfinite(lo)
        cov = np.mean((lo[has] <= gt[has]) & (gt[has] <= hi[has])) if has.any() else float("nan")
        width = np.median((hi[has] - lo[has]) / s[has]) if has.any() else float("nan")
        fcov = np.mean((flo <= gt) & (gt <= fhi))
        fwidth = np.median((fhi - flo) / fs)
        print(
            f"| {seq} | {len(items)} | {ok.sum()} | {filled} | {err:.4f} | {ferr:.4f} | {cov:.2f} | "
            f"{width:.3f} | {fcov:.2f} | {fwidth:.3f} |"
        )


if __name__ == "__main__":
    for arg in sys.argv[1:]:
        report(Path(arg))
