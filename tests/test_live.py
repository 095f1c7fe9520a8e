"""Live streams in (issue 27): the newest frame each time with the drops counted, each frame's
latency, a clean end on SIGTERM or at --end, a stream whose frame size changes, and bad sources
refused in one line with nothing written. The streams are real: a process serving MPEG-TS over
loopback TCP in real time (tests/live_server.py), or a named pipe."""

from __future__ import annotations

import csv
import io
import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from contextlib import contextmanager
from pathlib import Path

import av
import numpy as np
from conftest import KITTI_RAW, MODELS, requires_shared
from helpers import assert_one_line_refusal, run_predict
from live_server import synthetic_frames
from PIL import Image

from roadscale.cli import main
from roadscale.io.live import is_live_source

HERE = Path(__file__).resolve().parent
SYNTHETIC = ["--intrinsics", "200,200,160,48", "--depth-model", "shipped"]  # live_server's road


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


@contextmanager
def live_camera(fps: float, seconds: float, *images: Path):
    """A camera streaming ``images`` (else a synthetic road) at ``fps`` over TCP; its URL."""
    port = _free_port()
    server = [
        sys.executable,
        str(HERE / "live_server.py"),
        str(port),
        str(fps),
        str(seconds),
        *map(str, images),
    ]
    proc = subprocess.Popen(server, stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "ready"
        time.sleep(0.3)  # from "ready" to listening
        yield f"tcp://127.0.0.1:{port}"
    finally:
        proc.kill()
        proc.wait()


def _ts_bytes(frames: list[np.ndarray]) -> bytes:
    buffer = io.BytesIO()
    with av.open(buffer, mode="w", format="mpegts") as out:
        stream = out.add_stream("mpeg2video", rate=30)
        stream.height, stream.width = frames[0].shape[:2]
        stream.pix_fmt = "yuv420p"
        for rgb in frames:
            out.mux(stream.encode(av.VideoFrame.from_ndarray(rgb, format="rgb24")))
        out.mux(stream.encode())
    return buffer.getvalue()


@contextmanager
def named_pipe(tmp_path: Path, *parts: list[np.ndarray], fps: float | None = 30.0):
    """A FIFO that a thread fills once a reader opens it with MPEG-TS streams of each part's frames,
    one after another (a camera that changes its frame size between parts): in real time at
    ``fps``, or all at once (None)."""
    fifo = tmp_path / "camera.ts"
    os.mkfifo(fifo)

    def fill():
        try:
            with open(fifo, "wb") as pipe:
                if fps is None:
                    pipe.write(b"".join(map(_ts_bytes, parts)))
                    return
                start, sent = time.monotonic(), 0
                for frames in parts:
                    with av.open(pipe, mode="w", format="mpegts") as out:
                        stream = out.add_stream("mpeg2video", rate=round(fps))
                        stream.height, stream.width = frames[0].shape[:2]
                        stream.pix_fmt = "yuv420p"
                        for rgb in frames:
                            out.mux(stream.encode(av.VideoFrame.from_ndarray(rgb, format="rgb24")))
                            sent += 1
                            time.sleep(max(0.0, start + sent / fps - time.monotonic()))
                        out.mux(stream.encode())
        except (BrokenPipeError, av.error.FFmpegError):
            pass  # the reader stopped early

    threading.Thread(target=fill, daemon=True).start()
    yield fifo


def _rows(out: Path) -> list[dict]:
    return list(csv.DictReader(open(out / "calibration.csv")))


def test_what_is_a_live_source(tmp_path):
    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    assert all(
        map(
            is_live_source,
            ["rtsp://cam.local/stream1", "udp://@:5000", "http://x/y.mjpg", "/dev/video0", str(fifo)],
        )
    )
    assert not any(map(is_live_source, ["drive.mp4", "frames/", "*.png", str(tmp_path)]))


@requires_shared
def test_a_live_camera_gives_the_metres_of_its_newest_frames_and_sigterm_ends_it_whole(tmp_path):
    # One real KITTI frame (its sides made even for 4:2:0) streamed at 30 frames/s.
    drive = KITTI_RAW / "2011_09_26" / "2011_09_26_drive_0060_sync" / "image_02" / "data"
    image = tmp_path / "frame.png"
    Image.fromarray(np.asarray(Image.open(drive / "0000000010.png"))[:374]).save(image)
    common = ["--calib", KITTI_RAW / "2011_09_26" / "calib_cam_to_cam.txt",
              "--depth-model", MODELS / "rtmonodepth-s" / "mono_640x192", "--outputs", "depth"]  # fmt: skip
    out = tmp_path / "live"
    with live_camera(30, 120, image) as url:
        command = [sys.executable, "-m", "roadscale", "predict", url, *map(str, common), "-o", str(out)]
        proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and proc.poll() is None:
            log = out / "frames.jsonl"
            if log.is_file() and len(log.read_text().splitlines()) >= 4:
                break
            time.sleep(0.2)
        proc.send_signal(signal.SIGTERM)
        stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 0, stderr
    assert "SIGTERM: ending the live stream" in stdout + stderr and "Traceback" not in stderr
    rows = _rows(out)
    assert len(rows) >= 4 and len(rows) == len((out / "frames.jsonl").read_text().splitlines())
    live = json.loads((out / "manifest.json").read_text())["live"][0]
    assert live["ended"] == "stopped by SIGTERM" and live["frames_taken"] == len(rows)
    assert live["frames_decoded"] == live["frames_taken"] + live["frames_dropped"] + (
        live["frames_decoded"] > len(rows) + live["frames_dropped"]
    )
    # The newest frame each time: the networks take far longer than a frame's 33 ms, so frames
    # are dropped, not queued, and each frame's latency stays about one frame of work.
    indices = [int(r["frame_index"]) for r in rows]
    assert indices == sorted(set(indices)) and sum(int(r["dropped_before"]) for r in rows[1:]) > 0
    latencies = np.array([float(r["latency_ms"]) for r in rows])
    assert (latencies > 0).all() and latencies.max() < 10_000
    assert not list(out.rglob("*.tmp*"))
    for row in rows:
        assert np.load(out / "depth" / f"{row['frame']}.npy").shape == (374, 1242)
    # The metres of the streamed frame are the file's, but for the stream's compression.
    still = tmp_path / "still"
    proc = run_predict(image, *common, "-o", still)
    assert proc.returncode == 0, proc.stderr
    reference = float(_rows(still)[0]["scale"])
    scales = np.array([float(r["scale"]) for r in rows])
    assert np.abs(scales / reference - 1).max() < 0.03, (scales, reference)


def test_a_stream_ends_at_end_or_its_own_end_and_a_frame_size_change_ends_the_run_with_its_frames_written(
    tmp_path,
):
    small = synthetic_frames() * 20  # 5.3 s at 30 frames/s: the process starts within it
    large = [np.asarray(Image.fromarray(f).resize((640, 192))) for f in small[:16]]

    with named_pipe(tmp_path, small, large) as fifo:
        out = tmp_path / "until"
        proc = run_predict(fifo, *SYNTHETIC, "--end", "0.5", "-o", out)
    assert proc.returncode == 0, proc.stderr
    times = [float(r["timestamp"]) for r in _rows(out)]  # stream time; the models loaded meanwhile
    assert times and max(times) - min(times) <= 0.5 and times == sorted(times)
    assert json.loads((out / "manifest.json").read_text())["live"][0]["ended"] == "0.5 s of stream taken"

    # A stream that stops ends the run cleanly; one given all at once (a pipe filled faster than
    # real time) leaves the newest frame for the networks when they are ready.
    (tmp_path / "short").mkdir()
    with named_pipe(tmp_path / "short", synthetic_frames() * 4, fps=None) as fifo:
        out = tmp_path / "stopped"
        proc = run_predict(fifo, *SYNTHETIC, "-o", out)
    assert proc.returncode == 0, proc.stderr
    assert [int(r["frame_index"]) for r in _rows(out)] == [31]
    assert (
        json.loads((out / "manifest.json").read_text())["live"][0]["ended"]
        == "the stream ended after 32 frames"
    )

    (tmp_path / "second").mkdir()
    with named_pipe(tmp_path / "second", small, large) as fifo:
        out = tmp_path / "changed"
        proc = run_predict(fifo, *SYNTHETIC, "-o", out)
    errors = [line for line in proc.stderr.splitlines() if line.startswith("error:")]
    assert proc.returncode == 2 and len(errors) == 1, proc.stderr
    assert "frame size changed from 320x96 to 640x192" in errors[0] and "frames written" in errors[0]
    rows = _rows(out)
    assert rows and all(int(r["frame_index"]) < len(small) for r in rows)


def test_bad_live_sources_are_one_line_and_write_nothing(tmp_path, capfd):
    out = tmp_path / "out"
    refused = f"tcp://127.0.0.1:{_free_port()}"
    assert main(["predict", refused, *SYNTHETIC, "-o", str(out)]) == 2
    assert_one_line_refusal(capfd.readouterr(), "connection refused")

    with socket.socket() as silent:  # accepts, never sends a byte
        silent.bind(("127.0.0.1", 0))
        silent.listen()
        url = f"tcp://127.0.0.1:{silent.getsockname()[1]}"
        started = time.monotonic()
        assert main(["predict", url, *SYNTHETIC, "--stream-timeout", "1", "-o", str(out)]) == 2
        assert time.monotonic() - started < 10
    assert_one_line_refusal(capfd.readouterr(), "no answer within 1 s")

    if not Path("/dev/video9").exists():
        assert main(["predict", "/dev/video9", *SYNTHETIC, "-o", str(out)]) == 2
        assert_one_line_refusal(capfd.readouterr(), "no such video device")

    for extra, fragment in ((["--resume"], "cannot be resumed"), (["--every", "2"], "--every and --start")):
        folder = tmp_path / extra[0].strip("-")
        folder.mkdir()
        with named_pipe(folder, synthetic_frames()) as fifo:
            assert main(["predict", str(fifo), *SYNTHETIC, *extra, "-o", str(out)]) == 2
        assert_one_line_refusal(capfd.readouterr(), fragment)

    assert main(["adapt", refused, "--depth-model", "shipped", "--pose-warmup", "1", "-o", str(out)]) == 2
    assert_one_line_refusal(capfd.readouterr(), "a live stream; `roadscale predict` reads one")
    assert not out.exists()
