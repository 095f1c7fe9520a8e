"""Video in and out with PyAV (FFmpeg): streaming decode with bounded memory, atomic MP4 writing.

``iter_video_frames`` decodes one frame at a time (nothing but the current frame is
held), selecting every Nth frame between two times; ``write_mp4`` encodes frames
(an iterator) to H.264 into a temporary file renamed into place at the end, so a
killed run never leaves half a video.
"""

from __future__ import annotations

import math
import os
import tempfile
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from datetime import UTC, datetime
from fractions import Fraction
from pathlib import Path

import numpy as np

from ..errors import InputError, OutputError
from .atomic import _FILE_MODE, temp_tag_for, write_failure
from .images import check_frame_size

# PyAV imported where used: the command line starts, and the numpy core runs, without loading it.

__all__ = [
    "VIDEO_EXTS", "VideoInfo", "is_video", "probe_video", "check_video_complete", "iter_video_frames",
    "write_mp4",
]  # fmt: skip

VIDEO_EXTS = (".mp4", ".mov", ".avi", ".mkv", ".webm", ".m4v", ".ts")


def is_video(path: str | os.PathLike) -> bool:
    return Path(path).suffix.lower() in VIDEO_EXTS


@dataclass(frozen=True)
class VideoInfo:
    """What a video's header says: frame size (height, width), frames/s, frame count (0: unknown),
    duration, and the UTC time its recording began (``creation_time``, epoch seconds) where the
    container records one."""

    height: int
    width: int
    fps: float
    frames: int
    duration_s: float | None
    creation_time: float | None = None


def _open(path: Path):
    import av

    try:
        container = av.open(str(path), mode="r")
    except (av.error.FFmpegError, ValueError) as exc:
        raise InputError(
            f"{path}: not a readable video (FFmpeg: {_reason(exc)}): not a video, or a recording cut off "
            "before its index was written (untrunc can rebuild one from a good file of the same camera)"
        ) from None
    if not container.streams.video:
        container.close()
        raise InputError(f"{path}: the video has no frames (no video stream in it)")
    return container


def _durations(container, stream) -> tuple[float | None, float]:
    """(seconds the file says it holds, the slack a complete file may fall short of it by).

    The stream's own duration may be short by edit lists (two frames); the container's also
    covers its other streams (audio may run half a second past the last frame)."""
    rate = float(stream.average_rate or stream.base_rate or 30)
    if stream.duration and stream.time_base:
        seconds = float(stream.duration * stream.time_base)
        return seconds, max(2 / rate, 0.05 * seconds)
    if container.duration:
        seconds = float(container.duration) / 1_000_000  # FFmpeg's AV_TIME_BASE: microseconds
        return seconds, max(0.5, 0.05 * seconds)
    return None, 0.0


def probe_video(path: str | os.PathLike) -> VideoInfo:
    """The header of a video file; raises InputError when it cannot be decoded or has no frame."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such video file")
    container = _open(path)
    try:
        stream = container.streams.video[0]
        rate = stream.average_rate or stream.base_rate or Fraction(30)
        duration = _durations(container, stream)[0]
        frames = int(stream.frames or 0)
        # The first frame, decoded: its size as shown (a display matrix may turn it; some headers
        # give no size at all).
        first = next(_decode(container, path), None)
        if first is None:
            raise InputError(f"{path}: the video has no frames")
        height, width = first[2].shape[:2]
        check_frame_size(path, height, width, "video's frame")
        created = _creation_time(container.metadata) or _creation_time(stream.metadata)
        return VideoInfo(int(height), int(width), float(rate), frames, duration, created)
    finally:
        container.close()


def _creation_time(metadata) -> float | None:
    """A container's ``creation_time`` tag (ISO 8601, as MP4 and MKV muxers write it) as epoch
    seconds; None where absent, unreadable, or FFmpeg's zero date (1904 or 1970: none recorded)."""
    text = (metadata or {}).get("creation_time")
    if not text:
        return None
    try:
        stamp = datetime.fromisoformat(str(text).strip())
    except ValueError:
        return None
    stamp = stamp if stamp.tzinfo else stamp.replace(tzinfo=UTC)
    return stamp.timestamp() if stamp.year > 1971 else None


def _frames_after(container, stream, seconds: float, limit: int) -> list[float]:
    """Times (s) of up to ``limit`` frames decoded from a seek to ``seconds``; [] where none decodes."""
    import av

    container.seek(int(seconds / stream.time_base), stream=stream, backward=True)
    times = []
    try:
        for frame in container.decode(stream):
            if frame.pts is not None:
                times.append(float(frame.pts * frame.time_base))
            if len(times) >= limit:
                break
    except av.error.FFmpegError:
        pass
    return times


def check_video_complete(path: str | os.PathLike, end: float | None = None) -> None:
    """InputError when a video holds less than its header says (cut off), before any frame is used.

    The header's duration (the stream's, else the container's) against the last frame that
    decodes: found by a seek near the end, and where the data stops earlier, by halving the seek
    until frames decode. ``end`` (seconds, as ``--end``): a cut after it is not an error. The same
    check runs again as the frames are decoded (``_decode``), for files that give no duration.
    """
    path = Path(path)
    container = _open(path)
    try:
        stream = container.streams.video[0]
        header_s, slack_s = _durations(container, stream)
        if header_s is None or stream.time_base is None:
            return
        rate = float(stream.average_rate or stream.base_rate or 30)
        first = _frames_after(container, stream, 0.0, 1)
        if not first:
            return  # probe_video says what is wrong with a video whose first frame does not decode
        t0 = first[0]
        wanted = header_s if end is None else min(header_s, end)
        low, high = 0.0, max(0.0, t0 + header_s - 1.0)
        tail = _frames_after(container, stream, high, 10_000)
        if not tail:  # the data stops before the last second: the last seek that still decodes
            for _ in range(12):
                middle = (low + high) / 2
                if _frames_after(container, stream, middle, 1):
                    low = middle
                else:
                    high = middle
            tail = _frames_after(container, stream, low, 10_000)
        decoded_s = (max(tail) if tail else t0) - t0 + 1 / rate
        if decoded_s >= wanted - 1e-6 or decoded_s >= header_s - slack_s:
            return
        raise InputError(
            f"{path}: the video is cut off: it decodes to {decoded_s:.1f} s of the {header_s:.1f} s its "
            f"header gives (a recording interrupted, or a copy not finished); run again with --end "
            f"{_floor_cs(decoded_s):.2f} to take it as it is"
        )
    finally:
        container.close()


def _upright(frame) -> np.ndarray:
    """(H, W, 3) uint8 RGB of a decoded frame as a player shows it: turned by the stream's display
    matrix (a phone held upside down or upright stores its frames turned, and says so there)."""
    image = frame.to_ndarray(format="rgb24")
    turns = round((getattr(frame, "rotation", 0) or 0) / 90) % 4  # counterclockwise quarter turns
    return np.ascontiguousarray(np.rot90(image, turns)) if turns else image


def _reason(exc: BaseException) -> str:
    """FFmpeg's words for an error, without the errno and the file name PyAV adds."""
    return str(getattr(exc, "strerror", None) or exc).strip()


def _floor_cs(seconds: float) -> float:
    """``seconds`` rounded down to a hundredth: an --end that, printed, still ends after the last
    good frame's start and not after the stream's end (rounding up would ask for a frame that is not
    there)."""
    return math.floor(seconds * 100 + 1e-6) / 100


def _decode(container, path: Path, end: float | None = None) -> Iterator[tuple[int, float, np.ndarray]]:
    """Every frame of the first video stream; InputError when the stream stops early.

    Threaded decoding (the fast one) ends a damaged or cut-off stream quietly, so the frame
    count and duration the header gives are checked once decoding stops: a dashcam file cut
    off by a power loss must not pass for a short drive. ``end`` (seconds from the stream's
    first frame) is how far the caller reads; a cut beyond it is not an error.
    """
    import av

    stream = container.streams.video[0]
    stream.thread_type = "AUTO"
    rate = float(stream.average_rate or stream.base_rate or 30)
    index = 0
    first = last = None
    try:
        for frame in container.decode(stream):
            if frame.pts is not None and frame.time_base is not None:
                time = float(frame.pts * frame.time_base)
            else:
                time = index / rate
            first = time if first is None else first
            last = time
            yield index, time, _upright(frame)
            index += 1
    except av.error.FFmpegError as exc:
        good_s = 0.0 if last is None or first is None else last - first + 1 / rate
        raise InputError(
            f"{path}: the video is damaged at frame {index} (FFmpeg: {_reason(exc)}); run again with "
            f"--end {_floor_cs(good_s):.2f} to stop before the damage"
        ) from None
    if index == 0 or last is None or first is None:
        return
    _check_decoded_whole(container, stream, path, index, last - first + 1 / rate, end)


def _check_decoded_whole(
    container, stream, path: Path, index: int, decoded_s: float, end: float | None
) -> None:
    """InputError when decoding stopped (after ``index`` frames, ``decoded_s`` seconds) before the
    count or duration the file gives; a cut after ``end`` is not an error."""
    expected = int(stream.frames or 0)
    header_s, slack_s = _durations(container, stream)
    if end is not None and decoded_s >= end - 1e-6:
        return
    # One frame of slack for edit lists; every count and duration the file gives is checked (MKV and
    # WebM give only the container's duration; TS may give none).
    short_count = bool(expected) and index < expected - 1
    short_time = header_s is not None and decoded_s < header_s - slack_s
    short = short_count or short_time
    if short:
        of = f"{expected} frames" if expected else f"{header_s:.1f} s"
        raise InputError(
            f"{path}: the video is cut off: it decodes to {index} frames ({decoded_s:.1f} s) of the {of} its "
            f"header gives (a recording interrupted, or a copy not finished); run again "
            f"with --end {_floor_cs(decoded_s):.2f} to take it as it is"
        )


def iter_video_frames(
    path: str | os.PathLike, every: int = 1, start: float = 0.0, end: float | None = None
) -> Iterator[tuple[int, float, np.ndarray]]:
    """(frame index, time in seconds from the stream's start, (H, W, 3) uint8 RGB) of a video.

    Args:
        every: keep every Nth decoded frame (counted from the first frame at or after ``start``).
        start, end: seconds; frames before ``start`` or at/after ``end`` are skipped.

    Raises:
        InputError: unreadable, no frame at all (or none in [start, end)), or a frame whose size
            differs from the first frame's (the message gives the frame index).
    """
    path = Path(path)
    container = _open(path)
    try:
        first_time = None
        size = None
        kept = 0
        position = 0
        for index, time, rgb in _decode(container, path, end):
            if size is None:
                size = rgb.shape[:2]
            elif rgb.shape[:2] != size:
                raise InputError(
                    f"{path}: frame {index} is {rgb.shape[1]}x{rgb.shape[0]} but the video started "
                    f"{size[1]}x{size[0]}; the frame size must not change (split the video)"
                )
            if first_time is None:
                first_time = time
            t = time - first_time
            if t < start - 1e-9:
                continue
            if end is not None and t >= end - 1e-9:
                break
            if position % every == 0:
                kept += 1
                yield index, t, rgb
            position += 1
        if size is None:
            raise InputError(f"{path}: the video has no frames")
        if kept == 0:
            raise InputError(f"{path}: no frame between --start {start:g} s and --end {end} s")
    finally:
        container.close()


def write_mp4(
    path: str | os.PathLike,
    frames: Iterable[np.ndarray],
    fps: float,
    crf: int = 23,
    creation_time: str | None = None,
) -> int:
    """Encode (H, W, 3) uint8 RGB frames (H, W even) as an H.264 MP4, atomically; returns the count.

    ``creation_time``: an ISO 8601 UTC time recorded as the container's ``creation_time`` (as a
    dashcam records when it began), or None for none."""
    import av

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.{temp_tag_for(path)}.", suffix=".tmp")
    os.fchmod(fd, _FILE_MODE)
    os.close(fd)
    count = 0
    try:
        container = av.open(tmp, mode="w", format="mp4")
        if creation_time is not None:
            container.metadata["creation_time"] = creation_time
        try:
            stream = None
            for rgb in frames:
                if stream is None:
                    height, width = rgb.shape[:2]
                    stream = container.add_stream("libx264", rate=Fraction(fps).limit_denominator(1001))
                    stream.width, stream.height = width, height
                    stream.pix_fmt = "yuv420p"
                    stream.options = {"crf": str(crf), "preset": "veryfast"}
                frame = av.VideoFrame.from_ndarray(np.ascontiguousarray(rgb), format="rgb24")
                container.mux(stream.encode(frame))
                count += 1
            if stream is None:
                raise OutputError(f"{path}: no frames to write")
            container.mux(stream.encode())
        finally:
            container.close()
        os.replace(tmp, path)
    except OSError as exc:  # PyAV's FFmpeg errors are OSErrors: a full disk while encoding
        if isinstance(exc, FileNotFoundError | PermissionError):
            raise
        raise write_failure(path, exc) from None
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)
    return count
