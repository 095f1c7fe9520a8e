"""Vehicle speed: a CSV of time and speed, a KITTI OXTS folder, a GPX track, an NMEA 0183 log or a
ROS bag's odometry, twist or NavSatFix topic; its clock tied to the frames'; the distance driven
between times."""

from __future__ import annotations

import csv
import io
import math
import os
from dataclasses import dataclass, replace
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..io.bag import is_bag, read_speed_topic
from . import gnss
from .gnss import speeds_from_positions

__all__ = [
    "SpeedTrack",
    "read_speed",
    "read_kitti_timestamps",
    "EDGE_S",
    "FrameClock",
    "onto_frames_clock",
    "SPEED_FORMATS",
    "EPOCH_AFTER",
]

EDGE_S = 0.1
#: A speed CSV's speed column and its metres-per-second factor.
SPEED_COLUMNS = {"speed": 1.0, "speed_kmh": 1 / 3.6, "speed_mph": 0.44704}
#: 90 m/s is 324 km/h: above it, the file is in other units.
MAX_SPEED = 90.0
_MAX_CSV_BYTES = 64 << 20
#: Times above this (1973) are seconds since the Unix epoch, not seconds into a drive.
EPOCH_AFTER = 1e8
#: What ``read_speed`` reads, for help texts and messages.
SPEED_FORMATS = (
    "a CSV with time (s) and speed (m/s; or speed_kmh, speed_mph), a GPX track (.gpx), an NMEA 0183 log "
    "($GPRMC/$GPVTG), a ROS bag (its Odometry, TwistStamped or NavSatFix topic) or a KITTI OXTS folder"
)


@dataclass(frozen=True)
class SpeedTrack:
    """Speed samples: times (N,) seconds, ascending, and speeds (N,) metres per second."""

    times: np.ndarray
    speeds: np.ndarray
    source: str = "the speed file"
    #: Whether ``times`` are seconds since the Unix epoch (UTC): GNSS logs, bags, OXTS, a CSV of
    #: such times; else seconds into the drive.
    epoch: bool = False
    #: What reading it took or skipped, for the run's log (a GPX's speed from positions, NMEA
    #: sentences with bad checksums, the clocks' tie).
    notes: tuple[str, ...] = ()

    def check_covers(self, t0: float, t1: float, end_slack: float = 0.0) -> None:
        """InputError unless the samples cover t0-t1 seconds (``EDGE_S`` either side, and
        ``end_slack`` more at the end)."""
        first, last = float(self.times[0]), float(self.times[-1])
        if not (first - EDGE_S <= t0 <= t1 <= last + EDGE_S + end_slack):
            raise InputError(
                f"{self.source} covers {first:.3f}-{last:.3f} s, the frames {t0:.3f}-{t1:.3f} s on the "
                "frames' clock; a CSV's times are seconds from the first frame, a GNSS log's UTC: "
                "--speed-offset SECONDS moves the speed's clock onto the frames' (docs/robotics.md)"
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


def read_speed(path: str | os.PathLike, topic: str | None = None) -> SpeedTrack:
    """A speed file: a CSV with ``time`` (s) and ``speed`` (m/s) columns, a KITTI OXTS folder, a GPX
    track, an NMEA 0183 log (``odometry.gnss``) or a ROS bag's speed ``topic`` (the only
    Odometry, TwistStamped or NavSatFix topic where None; ``io.bag.read_speed_topic``).

    The CSV's speed may be ``speed_kmh`` or ``speed_mph`` instead (converted to m/s). Column
    names are read without case or spaces; the delimiter may be ``,``, ``;`` (then ``0,5`` is a
    decimal comma) or a tab; blank lines are skipped; other columns are ignored.

    For an OXTS folder the speed is ``vf`` (forward velocity) of ``data/*.txt`` at the times of
    ``timestamps.txt`` (seconds since the epoch, as the frames' KITTI timestamps). A CSV's times
    are seconds from the first frame (0 at a video's first frame, or frame k at k / fps), or
    seconds since the epoch where they are that large. GNSS logs and bags are UTC; their clock
    is tied to the frames' by ``onto_frames_clock``.
    """
    path = Path(path)
    if is_bag(path):
        return _read_bag_speed(path, topic)
    if topic is not None:
        raise InputError(f"{path}: --speed-topic is for a bag's speed; this speed file is no bag")
    if path.is_dir():
        return _read_oxts(path)
    if not path.is_file():
        raise InputError(f"{path}: no such speed file, bag or OXTS folder")

    if path.suffix.lower() == ".gpx":
        found = gnss.read_gpx(path)
    elif path.suffix.lower() == ".nmea" or gnss.looks_like_nmea(path):
        found = gnss.read_nmea(path)
    else:
        return _read_speed_csv(path)
    notes = []
    if found.speed_from == "positions":
        notes.append(f"{path.name}: the speed from successive positions (no Doppler speed in the log)")
    if found.skipped:
        notes.append(f"{path.name}: skipped {', '.join(found.skipped)} sentences")
    return replace(_track(path, found.times, found.speeds), epoch=True, notes=tuple(notes))


def _read_bag_speed(path: Path, topic: str | None) -> SpeedTrack:
    """A bag's speed topic, in stamp order (a recorder writes by arrival; the same stamp once)."""
    messages = read_speed_topic(path, topic)
    order = np.argsort(messages.times, kind="stable")
    times = messages.times[order]
    keep = np.r_[True, np.diff(times) > 0]
    times = times[keep]
    where = f"{path} {messages.topic}"
    notes = (
        [f"{where}: {messages.skipped} NavSatFix messages without a fix skipped"] if messages.skipped else []
    )
    if messages.positions is not None:
        lat, lon = messages.positions[order][keep].T
        if len(times) < 2:
            raise InputError(f"{where}: {len(times)} fix(es) with a position; a speed needs at least two")
        times, speeds = speeds_from_positions(times, lat, lon)
        notes.append(f"{where}: the speed from successive NavSatFix positions")
    else:
        assert messages.speeds is not None  # a twist's norm, message by message
        speeds = messages.speeds[order][keep]
    track = _track(Path(where), times, speeds)
    return replace(track, epoch=True, notes=tuple(notes))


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
    return replace(_track(path, stamps[index], np.asarray(speeds)), epoch=True)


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
    track = _track(path, np.asarray(times), np.asarray(speeds))
    return replace(track, epoch=bool(track.times[0] > EPOCH_AFTER))


def _cell(text: str) -> str:
    """A file's cell for a message: quoted, cut to 40 characters (a file may hold anything)."""
    return repr(text if len(text) <= 40 else text[:37] + "...")


def _track(path: Path, times: np.ndarray, speeds: np.ndarray) -> SpeedTrack:
    if len(times) < 2 or not np.all(np.isfinite(times)) or not np.all(np.isfinite(speeds)):
        raise InputError(f"{path}: {len(times)} sample(s); at least two finite samples are needed")
    if np.any(np.diff(times) <= 0):
        k = int(np.flatnonzero(np.diff(times) <= 0)[0]) + 1
        raise InputError(
            f"{path}: times must increase (sample {k + 1}: {times[k - 1]:.3f} then {times[k]:.3f} s)"
        )
    if np.any(speeds < 0):
        raise InputError(f"{path}: speeds must be >= 0 (metres per second)")
    if np.max(speeds) > MAX_SPEED:
        raise InputError(
            f"{path}: a speed of {np.max(speeds):g} m/s ({3.6 * np.max(speeds):.0f} km/h) is no car's: "
            "if the file is in km/h or mph, name the column speed_kmh or speed_mph"
        )
    return SpeedTrack(times, speeds, str(path))


@dataclass(frozen=True)
class FrameClock:
    """The clock of a drive's frames.

    Attributes:
        epoch: whether the frames' times are seconds since the Unix epoch (a bag's header stamps,
            a KITTI drive's timestamps) rather than seconds into the drive (a video's, k / fps).
        first: the first frame's time on that clock (before --every and --start).
        origin: for a clock into the drive, the UTC time (epoch seconds) of its 0 where the input
            says (a video's creation time), else None.
    """

    epoch: bool
    first: float = 0.0
    origin: float | None = None


def onto_frames_clock(track: SpeedTrack, clock: FrameClock, offset: float = 0.0) -> SpeedTrack:
    """``track`` with its times on the frames' ``clock``, plus ``offset`` seconds (--speed-offset:
    a speed logged at t belongs to the frame at t + offset); its notes say how the clocks were tied.

    - both UTC, or both into the drive: as they are;
    - a UTC speed, frames into the drive: the video's creation time as its first frame where it has
      one, else the speed's first sample (a logger started with the camera), said in the notes;
    - a speed into the drive (a CSV from 0), UTC frames: its 0 at the first frame.
    """
    if track.epoch == clock.epoch:
        shift, how = 0.0, ""
    elif track.epoch and clock.origin is not None:
        origin = datetime.fromtimestamp(clock.origin, UTC).isoformat(timespec="seconds")
        shift, how = -clock.origin, f"the video's creation time {origin} taken as its first frame"
    elif track.epoch:
        first = datetime.fromtimestamp(float(track.times[0]), UTC).isoformat(timespec="seconds")
        shift = -float(track.times[0])
        how = (
            f"the speed's first sample ({first} UTC) taken as the first frame (the frames carry no UTC time)"
        )
    else:
        shift, how = clock.first, "the speed's time 0 taken as the first frame"
    notes = list(track.notes)
    if how:
        notes.append(
            how + (f", then moved {offset:+g} s (--speed-offset)" if offset else "; --speed-offset moves it")
        )
    elif offset:
        notes.append(f"the speed's clock moved {offset:+g} s (--speed-offset)")
    return replace(track, times=track.times + shift + offset, epoch=clock.epoch, notes=tuple(notes))
