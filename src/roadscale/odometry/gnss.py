"""Speed from satellite navigation logs: GPX tracks and NMEA 0183 sentences.

Both give times in UTC (seconds since the Unix epoch here), so their speed lies on the clock of the
frames only once the two clocks are tied (``odometry.speed.onto_frames_clock``).

A receiver's Doppler speed (NMEA's speed over ground, a GPX point's ``speed``) is used where the
log has it: it is far less noisy than the speed of successive positions, whose errors add up in a
short step. Positions give the speed where nothing else does: the horizontal distance between
successive fixes on the WGS 84 ellipsoid (the elevation is left out: a GNSS height jitters by
metres, and a road's grade of 10% changes the distance by 0.5%).
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ElementTree
from dataclasses import dataclass
from datetime import UTC, date, datetime, time
from pathlib import Path

import numpy as np

from ..errors import InputError

__all__ = [
    "GnssTrack",
    "read_gpx",
    "read_nmea",
    "nmea_checksum_ok",
    "ground_distance",
    "speeds_from_positions",
    "looks_like_nmea",
]

#: WGS 84: the semi-major axis (m) and the flattening.
_A = 6378137.0
_F = 1 / 298.257223563
_E2 = _F * (2 - _F)
_KNOT = 1852.0 / 3600.0  # m/s
_MAX_LOG_BYTES = 256 << 20


@dataclass(frozen=True)
class GnssTrack:
    """Speed samples of a satellite log: times (N,) seconds since the epoch (UTC), speeds (N,) m/s,
    where they came from ("doppler" or "positions"), and what was skipped (for the log)."""

    times: np.ndarray
    speeds: np.ndarray
    speed_from: str
    skipped: tuple[str, ...] = ()


def ground_distance(lat: np.ndarray, lon: np.ndarray) -> np.ndarray:
    """(N - 1,) metres between successive points (N,) of latitude and longitude in degrees, on the
    WGS 84 ellipsoid: the meridian and prime-vertical radii at each step's mid latitude, which
    for the steps of a track (metres to a few hundred metres) is exact to far below a GNSS fix."""
    phi, lam = np.radians(np.asarray(lat, float)), np.radians(np.asarray(lon, float))
    mid = (phi[1:] + phi[:-1]) / 2
    s2 = np.sin(mid) ** 2
    meridian = _A * (1 - _E2) / (1 - _E2 * s2) ** 1.5
    prime = _A / np.sqrt(1 - _E2 * s2)
    dlam = (lam[1:] - lam[:-1] + np.pi) % (2 * np.pi) - np.pi  # across the antimeridian
    north, east = meridian * np.diff(phi), prime * np.cos(mid) * dlam
    return np.hypot(north, east)


def speeds_from_positions(
    times: np.ndarray, lat: np.ndarray, lon: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(times, speeds) of a track of fixes: each step's distance over its time, at the step's
    middle time; times (N,) seconds, ascending; returns (N - 1,) each."""
    steps = ground_distance(lat, lon)
    dt = np.diff(times)
    return (times[1:] + times[:-1]) / 2, steps / dt


def _local(tag: str) -> str:
    return tag.rsplit("}", 1)[-1]


def _gpx_time(text: str | None, where: str) -> float:
    if not text:
        raise InputError(f"{where}: a track point without a <time>; speed needs the time of every point")
    try:
        stamp = datetime.fromisoformat(text.strip())
    except ValueError:
        raise InputError(f"{where}: <time> {text.strip()[:40]!r} is not an ISO 8601 time") from None
    if stamp.tzinfo is None:  # GPX times are UTC (the schema's xsd:dateTime, Z or an offset)
        stamp = stamp.replace(tzinfo=UTC)
    return stamp.timestamp()


def read_gpx(path: str | Path) -> GnssTrack:
    """The track points of a GPX file (1.0 or 1.1; every ``<trkpt>`` of every track and segment in
    order): their own ``speed`` (GPX 1.0's element, or an extension's, m/s) where every point has
    one, else the speed between successive positions.

    Raises:
        InputError: not GPX XML, a point without time or position, fewer than two points, times
            that do not increase.
    """
    path = Path(path)
    if path.stat().st_size > _MAX_LOG_BYTES:
        raise InputError(f"{path}: over {_MAX_LOG_BYTES >> 20} MiB; a GPX track of a drive is far smaller")
    try:
        root = ElementTree.parse(path).getroot()
    except ElementTree.ParseError as exc:
        raise InputError(f"{path}: not a GPX file (XML: {exc})") from None
    if _local(root.tag) != "gpx":
        raise InputError(f"{path}: not a GPX file (its root element is <{_local(root.tag)}>, not <gpx>)")
    times, lat, lon, speed = [], [], [], []
    for k, point in enumerate(p for p in root.iter() if _local(p.tag) == "trkpt"):
        where = f"{path}: track point {k + 1}"
        try:
            lat.append(float(point.attrib["lat"]))
            lon.append(float(point.attrib["lon"]))
        except (KeyError, ValueError):
            raise InputError(f"{where}: lat and lon must be numbers (degrees)") from None
        children = {_local(c.tag): c.text for c in point.iter() if c is not point}
        times.append(_gpx_time(children.get("time"), where))
        speed.append(children.get("speed"))
    if len(times) < 2:
        raise InputError(f"{path}: {len(times)} track point(s) (<trkpt>); a speed needs at least two")
    t = _increasing(path, np.asarray(times), "track points' times")
    if all(s is not None for s in speed):
        try:
            return GnssTrack(t, np.asarray([float(s) for s in speed]), "doppler")
        except ValueError:
            pass  # an extension's speed that is not a number: the positions still give one
    t_mid, v = speeds_from_positions(t, np.asarray(lat), np.asarray(lon))
    return GnssTrack(t_mid, v, "positions")


def _increasing(path: Path, times: np.ndarray, what: str) -> np.ndarray:
    back = np.flatnonzero(np.diff(times) <= 0)
    if back.size:
        k = int(back[0]) + 1
        raise InputError(
            f"{path}: the {what} go backwards or repeat at point {k + 1} "
            f"({times[k - 1]:.3f} then {times[k]:.3f} s); a log of one drive, in order, is needed"
        )
    return times


_SENTENCE = re.compile(r"\$([A-Z]{2})([A-Z]{3}),([^*\r\n]*)\*([0-9A-Fa-f]{2})")


def nmea_checksum_ok(body: str, checksum: str) -> bool:
    """Whether ``checksum`` (two hex digits) is the XOR of the characters of ``body`` (between
    ``$`` and ``*``)."""
    value = 0
    for char in body:
        value ^= ord(char)
    return value == int(checksum, 16)


def looks_like_nmea(path: Path) -> bool:
    """Whether the file's first kilobytes hold an NMEA sentence (``$GPRMC,...*hh``)."""
    try:
        with open(path, "rb") as f:
            head = f.read(4096).decode("ascii", errors="replace")
    except OSError:
        return False
    return _SENTENCE.search(head) is not None


def _nmea_time(field: str) -> time | None:
    try:
        hh, mm, ss = int(field[0:2]), int(field[2:4]), float(field[4:])
    except ValueError:
        return None
    if not (0 <= hh < 24 and 0 <= mm < 60 and 0 <= ss < 61):
        return None
    whole = int(ss)
    return time(hh, mm, min(whole, 59), round((ss - whole) * 1e6) % 1000000, tzinfo=UTC)


def _nmea_date(field: str) -> date | None:
    try:
        day, month, year = int(field[0:2]), int(field[2:4]), int(field[4:6])
        return date(2000 + year if year < 80 else 1900 + year, month, day)
    except ValueError:
        return None


class _NmeaFixes:
    """The speeds of an NMEA log's fixes by UTC time, sentence by sentence, and what was skipped."""

    def __init__(self) -> None:
        self.samples: dict[float, float] = {}
        self.counts = {"bad checksum": 0, "void fix": 0, "empty field": 0}
        self.day: date | None = None
        self.last_time: float | None = None

    def _utc(self, clock: str) -> float | None:
        at = _nmea_time(clock)
        return None if at is None or self.day is None else datetime.combine(self.day, at).timestamp()

    def rmc(self, cells: list[str]) -> None:
        if len(cells) < 9:
            self.counts["empty field"] += 1
            return
        self.day = _nmea_date(cells[8]) or self.day
        if cells[1] != "A":
            self.counts["void fix"] += 1
            return
        at = self._utc(cells[0])
        if at is None or not cells[6]:
            self.counts["empty field"] += 1
            return
        self.last_time = at
        self.samples[at] = float(cells[6]) * _KNOT

    def fix_time(self, cells: list[str]) -> None:  # GGA, ZDA: the time of the fix a VTG follows
        at = self._utc(cells[0]) if cells else None
        self.last_time = at if at is not None else self.last_time

    def vtg(self, cells: list[str]) -> None:
        if len(cells) < 7 or self.last_time is None or not cells[6]:
            self.counts["empty field"] += 1
            return
        self.samples.setdefault(self.last_time, float(cells[6]) / 3.6)


def read_nmea(path: str | Path) -> GnssTrack:
    """Speed over ground of an NMEA 0183 log: ``$--RMC`` sentences (UTC time, date, speed in knots;
    any talker: GP, GN, GL, GA, ...) and ``$--VTG`` (km/h), a VTG taking the time of the fix it
    follows where that fix's RMC gave no speed. A day's time of ``$--GGA`` or ``$--ZDA`` alone
    gives no speed. Sentences with a bad checksum, a void fix (status V) or empty fields are
    skipped and counted (``GnssTrack.skipped``), not fatal.

    Raises:
        InputError: no sentence read at all, fewer than two speeds with a time, times going back.
    """
    path = Path(path)
    if path.stat().st_size > _MAX_LOG_BYTES:
        raise InputError(f"{path}: over {_MAX_LOG_BYTES >> 20} MiB; an NMEA log of a drive is far smaller")
    text = path.read_bytes().decode("ascii", errors="replace")
    fixes = _NmeaFixes()
    handlers = {"RMC": fixes.rmc, "VTG": fixes.vtg, "GGA": fixes.fix_time, "ZDA": fixes.fix_time}
    sentences = 0
    for match in _SENTENCE.finditer(text):
        sentences += 1
        talker, kind, fields, checksum = match.groups()
        if not nmea_checksum_ok(f"{talker}{kind},{fields}", checksum):
            fixes.counts["bad checksum"] += 1
        elif kind in handlers:
            try:
                handlers[kind](fields.split(","))
            except ValueError:  # a speed field that is no number
                fixes.counts["empty field"] += 1
    if sentences == 0:
        raise InputError(f"{path}: no NMEA 0183 sentence ($GPRMC,...*hh) in it")
    skipped = tuple(f"{n} {what}" for what, n in fixes.counts.items() if n)
    if len(fixes.samples) < 2:
        raise InputError(
            f"{path}: {len(fixes.samples)} speed(s) with a UTC time and date in {sentences} sentences "
            f"(skipped: {', '.join(skipped) or 'none'}); speed needs $--RMC sentences (or $--VTG after a fix)"
        )
    # A receiver's sentences of one second hold its one fix: the same time twice is one sample.
    times = _increasing(path, np.asarray(list(fixes.samples)), "fixes' times")
    return GnssTrack(times, np.asarray(list(fixes.samples.values())), "doppler", skipped)
