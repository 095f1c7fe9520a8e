"""Vehicle speed: a CSV of time and speed, or a KITTI OXTS folder; the distance driven between times."""

from __future__ import annotations

import csv
import os
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from ..errors import InputError

__all__ = ["SpeedTrack", "read_speed", "read_kitti_timestamps", "EDGE_S"]

EDGE_S = 0.1


@dataclass(frozen=True)
class SpeedTrack:
    """Speed samples: times (N,) seconds, ascending, and speeds (N,) metres per second."""

    times: np.ndarray
    speeds: np.ndarray

    def distance(self, t0: float, t1: float) -> float:
        """Metres driven from time t0 to t1: the speed interpolated linearly, integrated (trapezoids).

        Up to ``EDGE_S`` beyond the first or last sample the speed is held (a camera's first frame
        may come a few milliseconds before the GPS's first record, as on KITTI).
        """
        if not (self.times[0] - EDGE_S <= t0 <= t1 <= self.times[-1] + EDGE_S):
            raise InputError(
                f"the speed file covers {self.times[0]:.3f}-{self.times[-1]:.3f} s, "
                f"not {t0:.3f}-{t1:.3f} s of the frames"
            )
        inside = (self.times > t0) & (self.times < t1)
        ts = np.r_[t0, self.times[inside], t1]
        vs = np.interp(ts, self.times, self.speeds)
        return float(np.sum((vs[1:] + vs[:-1]) * np.diff(ts)) / 2.0)


def read_kitti_timestamps(path: str | os.PathLike) -> np.ndarray:
    """Seconds (since the epoch, UTC) of a KITTI ``timestamps.txt`` (``2011-09-26 13:17:59.293761040``)."""
    path = Path(path)
    stamps = []
    for k, line in enumerate(path.read_text().splitlines()):
        if not line.strip():
            continue
        date, _, fraction = line.strip().partition(".")
        try:
            base = datetime.strptime(date, "%Y-%m-%d %H:%M:%S").replace(tzinfo=UTC).timestamp()
            stamps.append(base + float(f"0.{fraction or '0'}"))
        except ValueError:
            raise InputError(f"{path}: line {k + 1} is not a KITTI timestamp: {line.strip()!r}") from None
    if not stamps:
        raise InputError(f"{path}: no timestamps")
    return np.asarray(stamps)


def read_speed(path: str | os.PathLike) -> SpeedTrack:
    """A speed file: a CSV with ``time`` (s) and ``speed`` (m/s) columns, or a KITTI OXTS folder.

    For an OXTS folder the speed is ``vf`` (forward velocity) of ``data/*.txt`` at the times of
    ``timestamps.txt`` (seconds since the epoch, as the frames' KITTI timestamps). A CSV's times
    are seconds on the frames' clock: 0 at a video's first frame, or frame k at k / fps.
    """
    path = Path(path)
    if path.is_dir():
        data = sorted((path / "data").glob("*.txt"))
        if not data or not (path / "timestamps.txt").is_file():
            raise InputError(f"{path}: an OXTS folder holds data/*.txt and timestamps.txt")
        stamps = read_kitti_timestamps(path / "timestamps.txt")
        try:
            index = [int(f.stem) for f in data]  # a record's number is its line in timestamps.txt
        except ValueError:
            raise InputError(f"{path}: OXTS records are named by frame number (0000000000.txt)") from None
        if max(index) >= len(stamps):
            raise InputError(f"{path}: record {max(index)} but only {len(stamps)} timestamps")
        times = stamps[index]
        speeds = []
        for f in data:
            fields = f.read_text().split()
            if len(fields) < 30:
                raise InputError(f"{f}: an OXTS record has 30 numbers, this one {len(fields)}")
            speeds.append(float(fields[8]))  # vf: forward velocity, m/s
        return _track(path, times, np.asarray(speeds))
    if not path.is_file():
        raise InputError(f"{path}: no such speed file or OXTS folder")
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows or not {"time", "speed"} <= set(rows[0]):
        raise InputError(f"{path}: a speed CSV needs the columns time (s) and speed (m/s)")
    try:
        times = np.array([float(r["time"]) for r in rows])
        speeds = np.array([float(r["speed"]) for r in rows])
    except ValueError:
        raise InputError(f"{path}: time and speed must be numbers") from None
    return _track(path, times, speeds)


def _track(path: Path, times: np.ndarray, speeds: np.ndarray) -> SpeedTrack:
    if len(times) < 2 or not np.all(np.isfinite(times)) or not np.all(np.isfinite(speeds)):
        raise InputError(f"{path}: at least two finite samples are needed")
    if np.any(np.diff(times) <= 0):
        raise InputError(f"{path}: times must increase")
    if np.any(speeds < 0):
        raise InputError(f"{path}: speeds must be >= 0 (metres per second)")
    return SpeedTrack(times, speeds)
