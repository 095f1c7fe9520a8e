"""The interval floor of the depth networks it was measured for.

A frame's 90% interval (``calibration.confidence``) adds, in quadrature to the jackknife's
spread over the road points, a floor for what the road points cannot show: how far the road's
scale lies from the whole frame's, which depends on how the network's unit varies with distance,
so on the network and the images it sees. It is measured with ``scripts/interval_floor.py``
on frames with LiDAR that are not evaluation frames, and looked up here by the checkpoint's
content (``io.paths.files_sha256`` of ``encoder.pth`` and ``depth.pth``). Another network gets
``DEFAULT_FLOOR`` (measured on synthetic drives: likely too small for real video); measure yours
on a few LiDAR frames and pass ``--interval-floor``.

The sequence-level scale's interval (``temporal``) adds a jitter for how far one frame's scale
strays from the smooth one; it is the part of the floor that does not average out over frames.
Where a network's drives were too short to measure it, it is taken as the whole floor (the
error fully correlated from frame to frame: the wider, safe choice).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

# PIL (roadscale.io's readers) imported where used: the command line starts, and the numpy core runs, without
# loading it.

__all__ = [
    "MeasuredFloor", "DEFAULT_FLOOR", "DEFAULT_JITTER", "MAX_FLOOR", "MEASURED_FLOORS", "interval_floor_for",
    "resolve_interval", "widened",
]  # fmt: skip

#: The floor and the sequence jitter of a network not measured (the shipped network's).
DEFAULT_FLOOR = 0.056
DEFAULT_JITTER = 0.047
#: The largest floor a calibrator takes: a 90% interval of 0.19x-5.2x the scale, which says the
#: road cannot tell the metres (a camera far from anything the network saw widens up to it).
MAX_FLOOR = 1.0


@dataclass(frozen=True)
class MeasuredFloor:
    """A network's interval floor and sequence jitter (log-scale standard deviations), and whence.

    ``network`` is empty for a network nobody measured (the defaults). ``shift_floor``: the floor
    of its scale + shift calibration where that was measured (``scripts/interval_floor_frames.py``:
    what the interval must hold is then median(LiDAR) / median(ours), our metres being no multiple
    of the network's depth), else None (the scale floor serves).
    """

    floor: float
    jitter: float
    network: str = ""
    measured_on: str = ""
    shift_floor: float | None = None


MEASURED_FLOORS = {
    "fabc7d066ef4967edef1c94b203f95b510e3f846360b4bd73b5f2f951a9c622f": MeasuredFloor(
        DEFAULT_FLOOR,
        DEFAULT_JITTER,
        "roadscale's shipped synthetic RT-MonoDepth-S 64x192",
        "synthetic calibration drives 210-219 (neither trained on nor evaluated; 1,000 frames), ground "
        "detector (floor 0.056, jitter 0.043 online / 0.047 offline for 90%)",
    ),
    "11a091038fd9a56c08e88aadb4c50970ddc1cc489c895824ec59a295b1372d6f": MeasuredFloor(
        0.086,
        0.086,
        "RT-MonoDepth-S mono_640x192 (the official KITTI release)",
        "16 real KITTI frames of splits/interval_calibration.txt (drive 0023 left and right images, "
        "object frames 000000-000001), ground detector and ESPNetv2 pooled (0.0859 for 90%; scale + "
        "shift 0.0919); jitter taken as the floor (7-frame drives cannot measure it)",
        shift_floor=0.092,
    ),
}


def widened(floor: float, factor: float) -> float:
    """A floor or jitter widened by ``factor`` (a camera far from the training camera:
    ``camera.domain.DomainGap.interval_widening``), at most ``MAX_FLOOR``."""
    return min(floor * factor, MAX_FLOOR)


def interval_floor_for(checkpoint: str | os.PathLike | None) -> MeasuredFloor:
    """The floor and jitter of a depth checkpoint folder (the defaults, ``network`` empty, if unknown)."""
    from ..io.paths import files_sha256

    if checkpoint is None or not Path(checkpoint).is_dir():
        return MeasuredFloor(DEFAULT_FLOOR, DEFAULT_JITTER)
    key = files_sha256(Path(checkpoint) / name for name in ("encoder.pth", "depth.pth"))
    return MEASURED_FLOORS.get(key, MeasuredFloor(DEFAULT_FLOOR, DEFAULT_JITTER))


def resolve_interval(checkpoint, floor: float | None = None, kind=None) -> tuple[float, float, str]:
    """(floor, sequence jitter, what the log says) of a run: the checkpoint's measured values (for
    ``kind``, a ``CalibrationKind``: scale + shift has a floor of its own where measured), or
    ``floor`` when the user gives one (it serves as the jitter too: the safe, wider choice)."""
    if floor is not None:
        return floor, floor, f"scale intervals: floor {floor:g}, as given"
    measured = interval_floor_for(checkpoint)
    chosen = measured.floor
    if str(kind) == "scale+shift" and measured.shift_floor is not None:
        chosen = measured.shift_floor
    where = (
        f"measured for {measured.network} on {measured.measured_on}"
        if measured.network
        else "the default (not measured for this network: see --interval-floor)"
    )
    return chosen, measured.jitter, f"scale intervals: floor {chosen:g}, {where}"
