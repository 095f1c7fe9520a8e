"""A live camera for the tests: image files (or a synthetic road) as an MPEG-TS stream over TCP, in
real time, looping: ``python tests/live_server.py PORT FPS SECONDS [IMAGE ...]``.

It prints ``ready`` when it is about to listen, then serves one client (FFmpeg's ``tcp://...?listen``)
and ends after SECONDS of stream or when the client goes.
"""

from __future__ import annotations

import sys
import time

import av
import numpy as np
from PIL import Image


def synthetic_frames() -> list[np.ndarray]:
    """A grey road under a sky gradient, 320x96, shifting so that frames differ."""
    rows = np.linspace(60, 200, 96, dtype=np.uint8)[:, None, None]
    frames = []
    for k in range(8):
        image = np.broadcast_to(rows, (96, 320, 3)).copy()
        image[48:, :, 1] = 90
        image[60:, 40 * k : 40 * k + 20] = 230
        frames.append(image)
    return frames


def serve(port: int, fps: float, seconds: float, frames: list[np.ndarray]) -> None:
    height, width = (n - n % 2 for n in frames[0].shape[:2])  # 4:2:0 wants even sides
    print("ready", flush=True)
    out = av.open(f"tcp://127.0.0.1:{port}?listen=1", mode="w", format="mpegts")
    stream = out.add_stream("mpeg2video", rate=round(fps))
    stream.width, stream.height, stream.pix_fmt, stream.bit_rate = width, height, "yuv420p", 12_000_000
    start = time.monotonic()
    try:
        for i in range(round(seconds * fps)):
            rgb = np.ascontiguousarray(frames[i % len(frames)][:height, :width])
            for packet in stream.encode(av.VideoFrame.from_ndarray(rgb, format="rgb24")):
                out.mux(packet)
            time.sleep(max(0.0, start + (i + 1) / fps - time.monotonic()))
        for packet in stream.encode():
            out.mux(packet)
        out.close()
    except av.error.FFmpegError:  # the client went away: the camera stops too
        pass


if __name__ == "__main__":
    port, fps, seconds = int(sys.argv[1]), float(sys.argv[2]), float(sys.argv[3])
    images = [np.asarray(Image.open(p).convert("RGB")) for p in sys.argv[4:]]
    serve(port, fps, seconds, images or synthetic_frames())
