"""The interval floor: the log-scale error the road points cannot see, measured on calibration drives.

    python scripts/interval_floor.py OUT [OUT ...] [--level 0.9] [--made-with-floor 0.05]

Each OUT is a `roadscale evaluate` output folder, made with the floor ``--made-with-floor``
(the default 0.05; 0 for outputs made before it existed). Prints the floor f for which
`level` of the calibrated frames' GT-median scales fall in scale * exp(-+ z sqrt(se^2 + f^2)),
se the jackknife's standard error recovered from each frame's interval. Run it on frames that
are not evaluation frames (the synthetic default was measured on training drives 100 and 101;
the real one on `splits/interval_calibration.txt`, drive 0023 and the two object frames).
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path
from statistics import NormalDist

import numpy as np


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("outs", nargs="+", type=Path)
    parser.add_argument("--level", type=float, default=0.9)
    parser.add_argument("--made-with-floor", type=float, default=0.05)
    args = parser.parse_args()
    z = NormalDist().inv_cdf(0.5 + args.level / 2)
    err, se = [], []
    for out in args.outs:
        for r in csv.DictReader(open(out / "per_frame.csv")):
            if r["road_ok"] != "True" or not r["road_scale_low"]:
                continue
            s, lo, hi, gt = (float(r[k]) for k in ("road_scale", "road_scale_low", "road_scale_high",
                                                    "gt_median_scale"))  # fmt: skip
            err.append(abs(np.log(s / gt)))
            half = np.log(hi / lo) / (2 * z)
            se.append(np.sqrt(max(half**2 - args.made_with_floor**2, 0.0)))
    err, se = np.array(err), np.array(se)

    def coverage(floor):
        return float(np.mean(err <= z * np.sqrt(se**2 + floor**2)))

    lo, hi = 0.0, 1.0
    for _ in range(60):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if coverage(mid) < args.level else (lo, mid)
    print(
        f"{len(err)} frames; coverage with no floor {coverage(0.0):.3f}; "
        f"floor for {args.level:.0%}: {hi:.4f} (coverage {coverage(hi):.3f}); "
        f"median |log(scale / GT-median scale)| {np.median(err):.4f}, median jackknife se {np.median(se):.4f}"
    )


if __name__ == "__main__":
    main()
