"""Sequence-level scale: a robust filter over the per-frame road scales of a video.

The network's scale drifts slowly along a drive and the camera height does not change,
so a frame's scale is better known from its neighbours too, and a frame whose road is
hidden (a truck ahead) still gets one. The model is a random walk on the log-scale,

    x_t = x_(t-1) + w_t,  w_t ~ N(0, drift^2)        (the network's unit drifting)
    z_t = x_t + v_t,      v_t ~ N(0, r_t)             (frame t's road scale, when it has one)

with r_t from the frame's own 90% interval (``Calibration.scale_low/high``: more road
points, more inliers and a flatter fit give a narrower interval, so more weight) plus a
floor for what the interval cannot see. A measurement further than ``gate`` standard
deviations from the prediction is gated out (flag ``gated``), unless ``reset_after``
of them come in a row and agree with each other (the scale did jump: the filter restarts
there; outliers scatter and are kept out). A run that agrees but lies more than ``max_jump``
times away restarts the filter only after ``long_run`` frames in a row: the network's unit
moves by percents from frame to frame, and a road scale two or three times off for a few
frames is the road's depth corrupted (the strips of road beside a truck just ahead, fitted
consistently wrong), not the unit. Frames with no usable road are flagged ``filled`` and
take the filtered scale.

``ScaleTracker`` is causal (a stream: one ``update`` per frame); ``smooth_scales`` runs
the same filter forwards and a Rauch-Tung-Striebel smoother backwards over a whole
sequence (files: every frame sees the frames after it too).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from statistics import NormalDist

import numpy as np

from .calibration.floors import DEFAULT_JITTER
from .validation import check_number

__all__ = [
    "FusedScale",
    "ScaleTracker",
    "smooth_scales",
    "fuse_groups",
    "MEASURED",
    "FILLED",
    "GATED",
    "SEQUENCE_MODES",
]

MEASURED = "measured"
FILLED = "filled"
GATED = "gated"

_Z90 = NormalDist().inv_cdf(0.95)


@dataclass(frozen=True)
class FusedScale:
    """One frame's sequence-level scale.

    Attributes:
        scale: the fused scale (NaN before the first usable frame of an online filter).
        scale_low, scale_high: its interval at the tracker's ``level``.
        flag: "measured" (the frame's own scale was used), "gated" (it was rejected as an
            outlier) or "filled" (the frame had none).
    """

    scale: float
    scale_low: float
    scale_high: float
    flag: str


#: How a sequence's scales are fused (``fuse_groups``): "online" (causal, a ``ScaleTracker``, what a
#: car can do live) or "offline" (the whole sequence, ``smooth_scales``).
SEQUENCE_MODES = ("online", "offline")


def _measurement_variance(scale: float, low: float, high: float, floor: float, level_z: float) -> float:
    """r_t: the log-scale variance of a frame's own scale, from its interval, plus the floor."""
    if math.isfinite(low) and math.isfinite(high) and 0 < low <= scale <= high:
        half = (math.log(high) - math.log(low)) / 2.0
        return (half / level_z) ** 2 + floor**2
    return (2.0 * floor) ** 2  # no interval: a measurement of twice the floor's uncertainty


class ScaleTracker:
    """Causal robust filter over the log-scale of a stream of frames.

    Args:
        drift: expected change of the log-scale from one frame to the next (std; 0.02 = 2%).
        floor: uncertainty every frame's scale has beyond its own interval (log std; the
            calibrator's intervals already hold their measured floor, so this one is small).
        gate: measurements beyond this many standard deviations of the prediction are gated out.
        reset_after: this many gated frames in a row that agree restart the filter there.
        level: the coverage of the intervals it reports (and assumes the frames' ones have).
        jitter: how far one frame's own scale strays from the smooth one (log std); the reported
            interval is for the frame's scale, so it adds this to the filter's variance
            (``calibration.floors.DEFAULT_JITTER``, 0.047: measured for 90% coverage on synthetic
            calibration drives 210-219, offline 0.047 and online 0.043; never on training or
            evaluation frames).
        max_jump: a run of agreeing gated frames this many times away from the estimate, or less,
            restarts the filter after ``reset_after`` frames (1.6: just past the 1.5x by which the
            calibrator lets a frame's scale differ from its level-road scale).
        long_run: a run further away than ``max_jump`` restarts the filter after this many frames
            in a row (30: three seconds at 10 frames/s, longer than a truck stays just ahead).
    """

    def __init__(
        self,
        drift: float = 0.02,
        floor: float = 0.01,
        gate: float = 3.0,
        reset_after: int = 3,
        level: float = 0.9,
        jitter: float = DEFAULT_JITTER,
        max_jump: float = 1.6,
        long_run: int = 30,
    ):
        self.drift = check_number("drift", drift, 0.0, 1.0)
        self.max_jump = check_number("max_jump", max_jump, 1.0, None, low_open=True)
        self.jitter = check_number("jitter", jitter, 0.0, 1.0)
        self.floor = check_number("floor", floor, 0.0, 1.0, low_open=True)
        self.gate = check_number("gate", gate, 0.0, None, low_open=True)
        self.reset_after = check_number("reset_after", reset_after, 1, None, integer=True)
        self.long_run = check_number("long_run", long_run, self.reset_after, None, integer=True)
        self.level = check_number("level", level, 0.0, 1.0, low_open=True)
        self._z = NormalDist().inv_cdf(0.5 + self.level / 2.0)
        self.reset()

    def reset(self) -> None:
        """Forget the stream (a new drive)."""
        self.mean = math.nan  # posterior mean of the log-scale
        self.var = math.nan
        self._gated_run: list[tuple[float, float]] = []  # (log-scale, variance) of the gated frames
        self._gated_count = 0  # gated frames in a row

    def _report(self, flag: str) -> FusedScale:
        if not math.isfinite(self.mean):
            return FusedScale(math.nan, math.nan, math.nan, flag)
        half = self._z * math.sqrt(self.var + self.jitter**2)
        return FusedScale(math.exp(self.mean), math.exp(self.mean - half), math.exp(self.mean + half), flag)

    def _jumped(self) -> bool:
        """``reset_after`` gated frames in a row that agree with each other (within their 90%
        intervals): a real change of the unit, not a run of outliers (which scatter)."""
        if len(self._gated_run) < self.reset_after:
            return False
        values = [z for z, _ in self._gated_run]
        spread = max(values) - min(values)
        if spread > 2.0 * _Z90 * math.sqrt(max(r for _, r in self._gated_run)):
            return False
        near = abs(float(np.mean(values)) - self.mean) <= math.log(self.max_jump)
        return near or self._gated_count >= self.long_run

    def step(self, scale: float, low: float = math.nan, high: float = math.nan) -> tuple[FusedScale, dict]:
        """``update`` that also returns the filter's internals (prior, posterior) for a smoother."""
        prior_mean = self.mean
        prior_var = self.var + self.drift**2 if math.isfinite(self.var) else math.nan
        usable = math.isfinite(scale) and scale > 0
        flag = FILLED
        if usable:
            z = math.log(scale)
            r = _measurement_variance(scale, low, high, self.floor, _Z90)
            if not math.isfinite(prior_mean):
                self.mean, self.var, flag = z, r, MEASURED
            else:
                innovation = z - prior_mean
                if abs(innovation) > self.gate * math.sqrt(prior_var + r):
                    self._gated_run = [*self._gated_run, (z, r)][-self.reset_after :]
                    self._gated_count += 1
                    if self._jumped():  # the scale did jump: restart here
                        self.mean, self.var, flag, self._gated_run = z, r, MEASURED, []
                        self._gated_count = 0
                        return self._report(flag), {"prior": (math.nan, math.nan), "post": (z, r)}
                    self.mean, self.var, flag = prior_mean, prior_var, GATED
                else:
                    gain = prior_var / (prior_var + r)
                    self.mean = prior_mean + gain * innovation
                    self.var = (1.0 - gain) * prior_var
                    self._gated_run = []
                    self._gated_count = 0
                    flag = MEASURED
        elif math.isfinite(prior_mean):
            self.mean, self.var = prior_mean, prior_var
        return self._report(flag), {"prior": (prior_mean, prior_var), "post": (self.mean, self.var)}

    def update(self, scale: float, low: float = math.nan, high: float = math.nan) -> FusedScale:
        """Take frame t's own scale (NaN: no usable road) and its interval; give the fused scale."""
        return self.step(scale, low, high)[0]


def smooth_scales(scales, lows=None, highs=None, **tracker_options) -> list[FusedScale]:
    """Offline fusion of one sequence: the tracker forwards, then an RTS smoother backwards.

    Args:
        scales: (T,) per-frame scales in frame order, NaN where a frame has none.
        lows, highs: (T,) their intervals (NaN where unknown), or None.
        tracker_options: ``ScaleTracker``'s parameters (drift, floor, gate, reset_after, level,
            jitter, max_jump, long_run), its defaults where not given.

    Returns:
        T ``FusedScale``; every frame has a scale once any frame of the sequence has one.
    """
    scales = np.asarray(scales, dtype=np.float64)
    lows = np.full_like(scales, np.nan) if lows is None else np.asarray(lows, dtype=np.float64)
    highs = np.full_like(scales, np.nan) if highs is None else np.asarray(highs, dtype=np.float64)
    tracker = ScaleTracker(**tracker_options)
    flags, priors, posts = [], [], []
    for s, lo, hi in zip(scales, lows, highs, strict=True):
        fused, state = tracker.step(float(s), float(lo), float(hi))
        flags.append(fused.flag)
        priors.append(state["prior"])
        posts.append(state["post"])
    n = len(scales)
    mean = np.array([p[0] for p in posts])
    var = np.array([p[1] for p in posts])
    for t in range(n - 2, -1, -1):  # Rauch-Tung-Striebel, with restarts as segment boundaries
        if not math.isfinite(mean[t]):
            mean[t], var[t] = mean[t + 1], var[t + 1] + tracker.drift**2  # before the first measurement
            continue
        prior_mean, prior_var = priors[t + 1]
        if not math.isfinite(prior_mean):
            continue  # frame t+1 restarted the filter: no link back across the jump
        gain = var[t] / prior_var
        mean[t] = mean[t] + gain * (mean[t + 1] - prior_mean)
        var[t] = var[t] + gain**2 * (var[t + 1] - prior_var)
    z = NormalDist().inv_cdf(0.5 + tracker.level / 2.0)
    out = []
    for m, v, flag in zip(mean, var, flags, strict=True):
        if not math.isfinite(m):
            out.append(FusedScale(math.nan, math.nan, math.nan, flag))
            continue
        half = z * math.sqrt(max(v, 0.0) + tracker.jitter**2)
        out.append(FusedScale(math.exp(m), math.exp(m - half), math.exp(m + half), flag))
    return out


def fuse_groups(
    calibrations: list[dict],
    groups: list[str],
    mode: str = "offline",
    jitter: float | Mapping[str, float] = DEFAULT_JITTER,
) -> list[FusedScale]:
    """Fuse per-frame calibrations (dicts with ok, scale, scale_low, scale_high) group by group.

    Frames of one group (a drive, a folder) are fused in the order given; ``mode`` "offline"
    (``smooth_scales``) or "online" (a fresh ``ScaleTracker`` per group). Frames that are not
    ok count as having no scale. ``jitter``: as ``ScaleTracker``'s (the depth network's,
    ``calibration.floors``), or each group's (a camera far from the training camera widens it).
    """
    if mode not in SEQUENCE_MODES:
        raise ValueError(f"mode must be one of {SEQUENCE_MODES}, got {mode!r}")

    def value(cal: dict, key: str) -> float:
        v = cal.get(key)
        return float(v) if v is not None and cal.get("ok") else math.nan

    out: list = [None] * len(calibrations)
    for group in dict.fromkeys(groups):
        index = [i for i, g in enumerate(groups) if g == group]
        columns = [[value(calibrations[i], k) for i in index] for k in ("scale", "scale_low", "scale_high")]
        group_jitter = jitter if isinstance(jitter, (int, float)) else jitter[group]
        if mode == "offline":
            fused = smooth_scales(*columns, jitter=group_jitter)
        else:
            tracker = ScaleTracker(jitter=group_jitter)
            fused = [tracker.update(*values) for values in zip(*columns, strict=True)]
        for i, f in zip(index, fused, strict=True):
            out[i] = f
    return out
