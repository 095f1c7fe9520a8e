"""Vehicle speed: a CSV of time and speed, or a KITTI OXTS folder; the distance driven between times."""

from __future__ import annotations

import csv
import io
import math
import os
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from ..errors import InputError

__all__ = ["SpeedTrack", "read_speed", "read_kitti_timestamps", "EDGE_S"]

EDGE_S = 0.1
#: A speed CSV's speed column and its metres-per-second factor.
SPEED_COLUMNS = {"speed": 1.0, "speed_kmh": 1 / 3.6, "speed_mph": 0.44704}
#: 90 m/s is 324 km/h: above it, the file is in other units.
MAX_SPEED = 90.0
_MAX_CSV_BYTES = 64 << 20


@dataclass(frozen=True)
class SpeedTrack:
    """Speed samples: times (N,) seconds, ascending, and speeds (N,) metres per second."""

    times: np.ndarray
    speeds: np.ndarray
    source: str = "the speed file"

    def check_covers(self, t0: float, t1: float, end_slack: float = 0.0) -> None:
        """InputError unless the samples cover t0-t1 seconds (``EDGE_S`` either side, and
        ``end_slack`` more at the end)."""
        first, last = float(self.times[0]), float(self.times[-1])
        if not (first - EDGE_S <= t0 <= t1 <= last + EDGE_S + end_slack):
            raise InputError(
                f"{self.source} covers {first:.3f}-{last:.3f} s, the frames {t0:.3f}-{t1:.3f} s: its times "
                "are seconds from the video's first frame (or KITTI timestamps for a KITTI drive)"
            )

    def distance(self, t0: float, t1: float) -> float:
        """Metres driven from time t0 to t1: the speed interpolated linearly, integrated (trapezoids).

        Up to ``EDGE_S`` beyond the first or last sample the speed is held (a camera's first frame
        may come a few milliseconds before the GPS's first record, as on KITTI).
        """
        self.check_covers(t0, t1)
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

    The CSV's speed may be ``speed_kmh`` or ``speed_mph`` instead (converted to m/s). Column
    names are read without case or spaces; the delimiter may be ``,``, ``;`` (then ``0,5`` is a
    decimal comma) or a tab; blank lines are skipped; other columns are ignored.

    For an OXTS folder the speed is ``vf`` (forward velocity) of ``data/*.txt`` at the times of
    ``timestamps.txt`` (seconds since the epoch, as the frames' KITTI timestamps). A CSV's times
    are seconds on the frames' clock: 0 at a video's first frame, or frame k at k / fps.
    """
    path = Path(path)
    if path.is_dir():
        return _read_oxts(path)
    if not path.is_file():
        raise InputError(f"{path}: no such speed file or OXTS folder")
    return _read_speed_csv(path)


def _read_oxts(path: Path) -> SpeedTrack:
    """``vf`` of a KITTI OXTS folder's records at its timestamps."""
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
    speeds = []
    for f in data:
        fields = f.read_text(errors="replace").split()
        if len(fields) < 30:
            raise InputError(f"{f}: an OXTS record has 30 numbers, this one {len(fields)}")
        try:
            speeds.append(float(fields[8]))  # vf: forward velocity, m/s
        except ValueError:
            raise InputError(f"{f}: field 9 (vf, m/s) is not a number: {_cell(fields[8])}") from None
    return _track(path, stamps[index], np.asarray(speeds))


def _csv_rows(path: Path) -> tuple[str, str, list[str], list[tuple[int, list[str]]]]:
    """(header line, delimiter, lower-case column names, (line number, cells) of each non-blank row)."""
    if path.stat().st_size > _MAX_CSV_BYTES:
        raise InputError(f"{path}: over {_MAX_CSV_BYTES >> 20} MiB; a speed log of a drive is far smaller")
    try:
        with open(path, newline="", encoding="utf-8-sig") as f:
            text = f.read()
    except UnicodeDecodeError as exc:
        raise InputError(f"{path}: not a CSV text file ({type(exc).__name__})") from None
    header = text.split("\n", 1)[0]
    # A spreadsheet in a comma-decimal locale writes ';', a logger may write tabs.
    delimiter = max((",", ";", "\t"), key=header.count)
    try:
        reader = csv.reader(io.StringIO(text), delimiter=delimiter)
        names = [name.strip().lower() for name in next(reader, [])]
        rows = [(reader.line_num, row) for row in reader if any(cell.strip() for cell in row)]
    except csv.Error as exc:
        raise InputError(f"{path}: not a CSV text file ({type(exc).__name__})") from None
    return header, delimiter, names, rows


def _read_speed_csv(path: Path) -> SpeedTrack:
    header, delimiter, names, rows = _csv_rows(path)
    unit = next((c for c in SPEED_COLUMNS if c in names), None)
    if "time" not in names or unit is None:
        raise InputError(
            f"{path}: a speed CSV needs a time column (s) and a speed column: speed (m/s), speed_kmh or "
            f"speed_mph (its header: {header.strip()[:80]!r})"
        )
    time_at, unit_at = names.index("time"), names.index(unit)
    times, speeds = [], []
    for line, row in rows:
        cells = [row[i].strip() if i < len(row) else "" for i in (time_at, unit_at)]
        if delimiter != ",":  # a decimal comma (0,5) where the comma is not the delimiter
            cells = [cell.replace(",", ".") if "." not in cell else cell for cell in cells]
        shown = ", ".join(_cell(c) for c in cells)
        try:
            time, speed = float(cells[0]), float(cells[1]) * SPEED_COLUMNS[unit]
        except ValueError:
            raise InputError(f"{path}: line {line}: time and {unit} must be numbers, got {shown}") from None
        if not (math.isfinite(time) and math.isfinite(speed)):
            raise InputError(f"{path}: line {line}: time and {unit} must be finite, got {shown}")
        times.append(time)
        speeds.append(speed)
    return _track(path, np.asarray(times), np.asarray(speeds))


def _cell(text: str) -> str:
    """A file's cell for a message: quoted, cut to 40 characters (a file may hold anything)."""
    return repr(text if len(text) <= 40 else text[:37] + "...")


def _track(path: Path, times: np.ndarray, speeds: np.ndarray) -> SpeedTrack:
    if len(times) < 2 or not np.all(np.isfinite(times)) or not np.all(np.isfinite(speeds)):
        raise InputError(f"{path}: at least two finite samples are needed")
    if np.any(np.diff(times) <= 0):
        raise InputError(f"{path}: times must increase")
    if np.any(speeds < 0):
        raise InputError(f"{path}: speeds must be >= 0 (metres per second)")
    if np.max(speeds) > MAX_SPEED:
        raise InputError(
            f"{path}: a speed of {np.max(speeds):g} m/s ({3.6 * np.max(speeds):.0f} km/h) is no car's: "
            "if the file is in km/h or mph, name the column speed_kmh or speed_mph"
        )
    return SpeedTrack(times, speeds, str(path))
