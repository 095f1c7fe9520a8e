"""The interval floor: the log-scale error the road points cannot see, measured on calibration drives.

    python scripts/interval_floor.py OUT [OUT ...] [--level 0.9] [--made-with-floor F]
    python scripts/interval_floor.py OUT [OUT ...] --sequence [--made-with-jitter J]

Each OUT is a `roadscale evaluate` output folder, made with the floor ``--made-with-floor``
(default: the package's DEFAULT_FLOOR, what `evaluate` uses for a network not measured; 0 for
outputs made before it existed; results.json's ``config`` says which). Prints the floor f for which
`level` of the calibrated frames' GT-median scales fall in scale * exp(-+ z sqrt(se^2 + f^2)),
se the jackknife's standard error recovered from each frame's interval. With ``--sequence``,
the same for the sequence-level scales (the offline and the online rows): the jitter j added to
the filter's variance, recovered from the intervals made with ``--made-with-jitter``. Run it on
frames that are neither training nor evaluation frames (the synthetic defaults were measured on
the shipped network's calibration drives 210-219; the real floor on
`splits/interval_calibration.txt`, drive 0023 and the two object frames).

    roadscale synth --out cal --seeds 210-219 --frames 100
    roadscale evaluate --split cal/splits/synth_0210.txt --kitti-root cal \
        --depth-model src/roadscale/pretrained/synth_rtmonodepth_s_64x192 --road-source ground -o ev_210
    (... each drive ...) python scripts/interval_floor.py ev_21? [--sequence]
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path
from statistics import NormalDist

import numpy as np

from roadscale.calibration.floors import DEFAULT_FLOOR, DEFAULT_JITTER


def _errors_and_spreads(outs: list[Path], prefix: str, z: float, made_with: float):
    """|log(scale / GT-median)| and the spread left once ``made_with`` is taken out, per frame."""
    err, spread = [], []
    for out in outs:
        for r in csv.DictReader(open(out / "per_frame.csv")):
            values = [r.get(f"{prefix}{k}", "") for k in ("", "_low", "_high")]
            if not all(values) or (prefix == "road_scale" and r["road_ok"] != "True"):
                continue
            s, lo, hi = (float(v) for v in values)
            err.append(abs(np.log(s / float(r["gt_median_scale"]))))
            half = np.log(hi / lo) / (2 * z)
            spread.append(np.sqrt(max(half**2 - made_with**2, 0.0)))
    return np.array(err), np.array(spread)


def _solve(err: np.ndarray, spread: np.ndarray, z: float, level: float) -> tuple[float, float]:
    """The smallest added standard deviation that gives ``level`` coverage, and that coverage."""

    def coverage(extra):
        return float(np.mean(err <= z * np.sqrt(spread**2 + extra**2)))

    lo, hi = 0.0, 1.0
    for _ in range(60):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if coverage(mid) < level else (lo, mid)
    return hi, coverage(hi)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("outs", nargs="+", type=Path)
    parser.add_argument("--level", type=float, default=0.9)
    parser.add_argument("--made-with-floor", type=float, default=DEFAULT_FLOOR)
    parser.add_argument("--sequence", action="store_true", help="the sequence rows' jitter instead")
    parser.add_argument("--made-with-jitter", type=float, default=DEFAULT_JITTER)
    args = parser.parse_args()
    z = NormalDist().inv_cdf(0.5 + args.level / 2)
    if args.sequence:
        for name, prefix in (("offline", "road_sequence_scale"), ("online", "road_online_scale")):
            err, spread = _errors_and_spreads(args.outs, prefix, z, args.made_with_jitter)
            jitter, covered = _solve(err, spread, z, args.level)
            print(f"{name}: {len(err)} frames; jitter for {args.level:.0%}: {jitter:.4f} "
                  f"(coverage {covered:.3f})")  # fmt: skip
        return
    err, se = _errors_and_spreads(args.outs, "road_scale", z, args.made_with_floor)
    floor, covered = _solve(err, se, z, args.level)
    print(
        f"{len(err)} frames; coverage with no floor {float(np.mean(err <= z * se)):.3f}; "
        f"floor for {args.level:.0%}: {floor:.4f} (coverage {covered:.3f}); "
        f"median |log(scale / GT-median scale)| {np.median(err):.4f}, median jackknife se {np.median(se):.4f}"
    )


if __name__ == "__main__":
    main()
