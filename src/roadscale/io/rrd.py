"""A Rerun recording of a run (``--rerun drive.rrd``, or ``--rerun spawn`` for a viewer): per frame
the image, its metric depth, the road mask, the camera, the point cloud and the road plane in 3D,
and the scale (with its interval), pitch and roll as time series, on two timelines: ``frame`` (the
frame's place in the run) and ``time`` (its timestamp: a bag's header stamp as a date, a video's
seconds as a duration).

Entities (the camera frame is the world: x right, y down, z forward, metres; Rerun's ``RDF``)::

    world                         ViewCoordinates RDF (static)
    world/camera/image            Pinhole (K, size) and the frame's image (JPEG)
    world/camera/image/depth      DepthImage, float32 metres (0: no depth)
    world/camera/image/road       SegmentationImage: 1 road, 0 not
    world/points                  Points3D, coloured, every ``POINT_STRIDE``-th pixel each way
    world/road_plane              Mesh3D: the fitted road plane over the paper's window
    calibration/scale             Scalars; also scale_low, scale_high, pitch_deg, roll_deg

Written atomically: to a temporary file beside ``path``, renamed when the recording closes.
"""

from __future__ import annotations

import io
import os
import tempfile
from pathlib import Path

import numpy as np
from PIL import Image

from ..errors import require_packages
from ..odometry.speed import EPOCH_AFTER
from .atomic import _FILE_MODE, temp_tag_for
from .pointcloud import depth_to_points

# rerun-sdk (optional extras) imported where used: a plain install runs without it.

__all__ = ["RerunRecording", "SPAWN", "POINT_STRIDE", "SCALAR_FIELDS"]

#: The ``--rerun`` value that opens a viewer instead of writing a file.
SPAWN = "spawn"
#: Points of every Nth pixel in each direction: a frame's cloud at 1/16 of its pixels (the depth
#: image holds them all) keeps a recording to about 0.7 MB a frame at 640x192 (measured).
POINT_STRIDE = 4
#: The calibration row's fields logged as time series.
SCALAR_FIELDS = ("scale", "scale_low", "scale_high", "pitch_deg", "roll_deg")
#: The road plane's patch drawn: the paper's flat-road window, |X| < 3 m, 2-30 m ahead.
_PLANE_X, _PLANE_Z = 3.0, (2.0, 30.0)


class RerunRecording:
    """A recording stream (``rerun-sdk``, the ``rerun`` extra) written to ``target`` (a ``.rrd``
    path) or shown in a spawned viewer (``SPAWN``). Thread-safe, as Rerun's stream is."""

    def __init__(self, target: str | os.PathLike, application_id: str = "roadscale"):
        require_packages("--rerun", ("rerun",), "rerun")
        import rerun as rr

        self._rr = rr
        self._stream = rr.RecordingStream(application_id)
        self._path: Path | None = None
        self._tmp: str | None = None
        if str(target) == SPAWN:
            self._stream.spawn()
        else:
            self._path = Path(target)
            prefix = f".{self._path.name}.{temp_tag_for(self._path)}."
            fd, self._tmp = tempfile.mkstemp(dir=self._path.parent, prefix=prefix, suffix=".tmp")
            os.fchmod(fd, _FILE_MODE)  # as every output of a run (mkstemp's own is 0600)
            os.close(fd)
            self._stream.save(self._tmp)
        self._stream.log("world", rr.ViewCoordinates.RDF, static=True)
        self._stream.log(
            "world/camera/image/road",
            rr.AnnotationContext([(0, "not road", (0, 0, 0, 0)), (1, "road", (40, 200, 80, 140))]),
            static=True,
        )

    def _at(self, ordinal: int, timestamp: float | None) -> None:
        self._stream.set_time("frame", sequence=ordinal)
        if timestamp is not None:
            if timestamp > EPOCH_AFTER:  # a date (a bag's stamp), not seconds into a video
                self._stream.set_time("time", timestamp=timestamp)
            else:
                self._stream.set_time("time", duration=timestamp)

    def scalars(self, ordinal: int, timestamp: float | None, row: dict) -> None:
        """The frame's calibration row as time series (``SCALAR_FIELDS``; a missing value is left out)."""
        self._at(ordinal, timestamp)
        self._log_scalars(row)

    def _log_scalars(self, row: dict) -> None:
        rr = self._rr
        for name in SCALAR_FIELDS:
            value = row.get(name)
            if isinstance(value, int | float) and np.isfinite(value):
                self._stream.log(f"calibration/{name}", rr.Scalars(float(value)))

    def frame(
        self,
        ordinal: int,
        timestamp: float | None,
        image: np.ndarray,
        K: np.ndarray,
        metric_depth: np.ndarray | None,
        road_mask: np.ndarray,
        row: dict,
        max_depth: float = 80.0,
    ) -> None:
        """One computed frame on the network's grid: ``image`` (h, w, 3) uint8, ``K`` (3, 3) pixels,
        ``metric_depth`` (h, w) metres (None without a scale), ``road_mask`` (h, w) bool, ``row``
        its calibration row (the plane's normal and offset in the depth's unit, the scale)."""
        rr = self._rr
        self._at(ordinal, timestamp)
        height, width = image.shape[:2]
        buffer = io.BytesIO()
        Image.fromarray(image).save(buffer, format="JPEG", quality=90)
        self._stream.log("world/camera/image", rr.Pinhole(image_from_camera=K, resolution=[width, height]))
        self._stream.log(
            "world/camera/image", rr.EncodedImage(contents=buffer.getvalue(), media_type="image/jpeg")
        )
        self._stream.log("world/camera/image/road", rr.SegmentationImage(road_mask.astype(np.uint8)))
        if metric_depth is not None:
            metres = np.where(np.isfinite(metric_depth) & (metric_depth > 0), metric_depth, 0.0)
            self._stream.log("world/camera/image/depth", rr.DepthImage(metres.astype(np.float32), meter=1.0))
            s = POINT_STRIDE
            small_K = K.copy()
            small_K[:2] /= s
            points, colours = depth_to_points(metric_depth[::s, ::s], small_K, image[::s, ::s], max_depth)
            self._stream.log("world/points", rr.Points3D(points, colors=colours))
        else:
            self._stream.log("world/camera/image/depth", rr.Clear(recursive=False))
            self._stream.log("world/points", rr.Clear(recursive=False))
        plane = _plane_quad(row)
        if plane is not None:
            quad = rr.Mesh3D(
                vertex_positions=plane,
                triangle_indices=[[0, 1, 2], [0, 2, 3]],
                vertex_colors=[(40, 200, 80)] * 4,
            )
            self._stream.log("world/road_plane", quad)
        else:
            self._stream.log("world/road_plane", rr.Clear(recursive=False))
        self._log_scalars(row)

    def close(self, keep: bool = True) -> None:
        """End the recording: with ``keep`` its file is renamed into place, else removed."""
        self._stream.flush()
        self._stream.disconnect()
        if self._tmp is not None and self._path is not None:
            if keep:
                os.replace(self._tmp, self._path)
            else:
                Path(self._tmp).unlink(missing_ok=True)  # ours: made in __init__
            self._tmp = None


def _plane_quad(row: dict) -> np.ndarray | None:
    """(4, 3) corners in metres of the row's road plane over the flat-road window, or None."""
    try:
        n = np.array([row["normal_x"], row["normal_y"], row["normal_z"]], dtype=np.float64)
        offset = float(row["offset"]) * float(row["scale"])
    except (KeyError, TypeError, ValueError):
        return None
    if not (np.all(np.isfinite(n)) and np.isfinite(offset)) or abs(n[1]) < 0.5:
        return None
    corners = [
        (-_PLANE_X, _PLANE_Z[0]),
        (_PLANE_X, _PLANE_Z[0]),
        (_PLANE_X, _PLANE_Z[1]),
        (-_PLANE_X, _PLANE_Z[1]),
    ]
    # n . (x, y, z) = offset, solved for y (the plane is the road below the camera: n points down)
    return np.array([(x, (offset - n[0] * x - n[2] * z) / n[1], z) for x, z in corners], dtype=np.float32)
