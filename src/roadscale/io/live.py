"""Live video in: a camera stream (RTSP, RTMP, HTTP, UDP, TCP, SRT), a V4L2 device or a named pipe,
read by PyAV (FFmpeg) with the latest frame winning.

A live source does not wait for its reader: ``LiveSource`` decodes in a thread of its own into a
one-frame slot, and ``frames()`` hands out the newest frame each time it is asked, counting the
frames it overwrote before anyone took them as dropped. So a slow consumer sees fewer frames, never
older ones: its latency stays one frame of work, and its memory one frame. Opening and every read
have a bounded wait (``open_timeout``, ``read_timeout``): a URL that never answers is an error, not
a hang.
"""

from __future__ import annotations

import os
import stat
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass
from urllib.parse import urlsplit

import numpy as np

from ..errors import InputError
from .images import check_frame_size

# PyAV imported where used: the command line starts, and the numpy core runs, without loading it.

__all__ = ["LIVE_SCHEMES", "OPEN_TIMEOUT_S", "LiveFrame", "LiveSource", "is_live_source", "live_label"]

#: URL schemes read as live streams (what FFmpeg's network protocols take).
LIVE_SCHEMES = ("rtsp", "rtsps", "rtmp", "rtmps", "http", "https", "udp", "tcp", "srt", "rtp")
#: Seconds to wait for a stream to open (and show its first frame), and for each frame after.
OPEN_TIMEOUT_S = 10.0


def is_live_source(text: str) -> bool:
    """Whether a command-line input names a live source: a URL of ``LIVE_SCHEMES``, a V4L2 device
    (``/dev/video*``) or a named pipe."""
    scheme = urlsplit(text).scheme.lower()
    if scheme in LIVE_SCHEMES:
        return True
    if text.startswith("/dev/video"):
        return True
    try:
        return stat.S_ISFIFO(os.stat(text).st_mode)
    except (OSError, ValueError):
        return False


def live_label(text: str) -> str:
    """A live source as it may be shown and logged: a URL without its password."""
    parts = urlsplit(text)
    if parts.password:
        netloc = f"{parts.username}:***@{parts.hostname}" + (f":{parts.port}" if parts.port else "")
        return parts._replace(netloc=netloc).geturl()
    return text


@dataclass(frozen=True)
class LiveFrame:
    """One frame handed out: its ``index`` among the frames decoded (0-based), its stream time
    ``time_s`` (s from the first frame), when it was decoded (``captured``, ``time.monotonic()``),
    the RGB image (H, W, 3) uint8, and how many frames were dropped since the last one handed out."""

    index: int
    time_s: float
    captured: float
    rgb: np.ndarray
    dropped_before: int


class LiveSource:
    """A live stream opened now (bounded wait), decoded in its own thread, latest frame wins.

    Attributes:
        label: the source as shown (a URL without its password); ``opened_at`` epoch seconds.
        size: (height, width) of its frames (of the first; a change ends the stream, ``ended``).
        fps: its frame rate as the stream says (30 where it says none).
        decoded, taken, dropped: frames decoded, handed out by ``frames``, and overwritten by a
            newer one before anyone took them.
        ended: why the stream ended (None while it runs).
        size_changed: True when it ended because its frame size changed.
    """

    def __init__(
        self,
        source: str,
        open_timeout: float = OPEN_TIMEOUT_S,
        read_timeout: float = OPEN_TIMEOUT_S,
    ) -> None:
        import av

        self.source, self.label = source, live_label(source)
        self.opened_at = time.time()  # epoch seconds: tells this opening's frames from another's
        self.read_timeout = float(read_timeout)
        device_format = "v4l2" if source.startswith("/dev/video") else None
        if source.startswith("/dev/") and not os.path.exists(source):
            raise InputError(
                f"{source}: no such video device (is the camera plugged in? v4l2-ctl --list-devices)"
            )
        try:
            self._container = av.open(
                source, mode="r", timeout=(open_timeout, read_timeout), format=device_format
            )
        except av.error.FFmpegError as exc:
            raise InputError(f"{self.label}: {_why(exc, open_timeout)}") from None
        if not self._container.streams.video:
            self._container.close()
            raise InputError(f"{self.label}: the stream has no video in it")
        self._stream = self._container.streams.video[0]
        self._stream.thread_type = "AUTO"
        rate = self._stream.average_rate or self._stream.codec_context.framerate or self._stream.guessed_rate
        self.fps = float(rate) if rate else 30.0
        self._frames = self._decode()
        first = self._next_frame(0)
        if first is None:
            self._container.close()
            raise InputError(f"{self.label}: no frame within {open_timeout:g} s of opening the stream")
        self.size = first.rgb.shape[:2]
        height, width = self.size
        try:
            check_frame_size(self.label, height, width, "stream's frame")
        except InputError:
            self._container.close()
            raise
        self.decoded, self.dropped, self.taken = 1, 0, 0
        self.ended: str | None = None
        self.size_changed = False
        self._stop_reason = "stopped"
        self._slot: LiveFrame | None = first
        self._taken = -1
        self._cond = threading.Condition()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="roadscale-live", daemon=True)
        self._thread.start()

    # The decoder thread -------------------------------------------------------------------------
    def _decode(self) -> Iterator:
        first_time = None
        for frame in self._container.decode(self._stream):
            pts = frame.pts
            seconds = float(pts * frame.time_base) if pts is not None and frame.time_base else None
            if seconds is not None:
                first_time = seconds if first_time is None else first_time
                seconds -= first_time
            yield seconds, frame.to_ndarray(format="rgb24")

    def _next_frame(self, index: int) -> LiveFrame | None:
        import av

        try:
            seconds, rgb = next(self._frames)
        except StopIteration:
            return None
        except av.error.FFmpegError:
            return None
        seconds = index / self.fps if seconds is None else seconds
        return LiveFrame(index, round(seconds, 6), time.monotonic(), rgb, 0)

    def _run(self) -> None:
        reason = None
        try:
            while not self._stop.is_set():
                frame = self._next_frame(self.decoded)
                if frame is None:
                    reason = f"the stream ended after {self.decoded} frames"
                    break
                if frame.rgb.shape[:2] != self.size:
                    (h0, w0), (h1, w1) = self.size, frame.rgb.shape[:2]
                    reason = f"its frame size changed from {w0}x{h0} to {w1}x{h1} at frame {frame.index}"
                    self.size_changed = True
                    break
                with self._cond:
                    self._slot = frame
                    self.decoded += 1
                    self._cond.notify_all()
        finally:
            with self._cond:
                self.ended = reason or self._stop_reason
                self._stop.set()
                self._cond.notify_all()
            self._container.close()

    # The consumer ---------------------------------------------------------------------------------
    def frames(self, until: float | None = None) -> Iterator[LiveFrame]:
        """The newest frame each time, until the stream ends, ``stop`` is called, or (``until``) a
        frame comes more than ``until`` seconds of stream time after the first one taken (the
        stream is stopped then: frames decoded while the caller was getting ready do not count)."""
        first: float | None = None
        while True:
            with self._cond:
                while (self._slot is None or self._slot.index <= self._taken) and not self._stop.is_set():
                    self._cond.wait(0.1)
                frame = self._slot
                if frame is None or frame.index <= self._taken:
                    return
                first = frame.time_s if first is None else first
                if until is not None and frame.time_s - first > until:
                    self._stop_reason = f"{until:g} s of stream taken"
                    self._stop.set()
                    return
                dropped = frame.index - self._taken - 1
                self._taken = frame.index
                self.dropped += dropped
                self.taken += 1
            yield LiveFrame(frame.index, frame.time_s, frame.captured, frame.rgb, dropped)

    def stop(self, reason: str = "stopped") -> None:
        """End the stream at its next frame, ``ended`` saying ``reason`` (safe from a signal
        handler: it only sets a flag)."""
        self._stop_reason = reason
        self._stop.set()

    def close(self) -> None:
        """Stop decoding (``ended`` keeps any reason given before) and wait, at most a read's
        timeout, for the decoder to let go of the stream."""
        self._stop.set()
        self._thread.join(self.read_timeout + 1.0)


def _why(exc, open_timeout: float) -> str:
    text = str(getattr(exc, "strerror", None) or exc)
    errno = getattr(exc, "errno", None)
    # PyAV ends a wait past its timeout through FFmpeg's interrupt callback: "Immediate exit requested".
    if errno in (110, 60) or any(w in text.lower() for w in ("timed out", "timeout", "immediate exit")):
        return f"no answer within {open_timeout:g} s (check the address, and that the camera streams)"
    if errno == 111 or "refused" in text.lower():
        return "connection refused (nothing serves a stream at that address and port)"
    if errno == 2:
        return "no such stream or device"
    return f"not a readable stream (FFmpeg: {text})"
