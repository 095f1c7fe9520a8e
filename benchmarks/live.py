"""A live camera into ``roadscale predict``: frames taken per second, drops, latency and memory over
a run, beside the bare torch depth network in the same run.

A process serves the 40 frames of drive 0060 in ../shared (cut to 1242x374 for 4:2:0), looping, as
an MPEG-TS stream over loopback TCP at 30 frames/s in real time (tests/live_server.py: the camera
shares this machine's cores). ``roadscale predict tcp://...`` takes the newest frame each time for
``--seconds`` of stream (``--end``), with the tables as its only outputs (``--outputs none``).
Per road source and ``--road-every``: frames taken a second, frames dropped, latency (decode to files
written) median and 95th percentile over the whole run and over its first and last quarters (a
latency that grew would show there), and the process's resident memory at a quarter of the run and
at its end (sampled from /proc every 0.2 s).

    python benchmarks/live.py [--seconds 20]
"""

from __future__ import annotations

import argparse
import csv
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from chain import ADAS, DRIVE, RTMONO, bare_network_ms
from PIL import Image

ROOT = Path(__file__).resolve().parents[1]
CALIB = DRIVE.parent / "calib_cam_to_cam.txt"
ROWS = (("ground detector", "ground", 1), ("road-segmentation-adas", f"adas:{ADAS}", 1),
        ("road-segmentation-adas", f"adas:{ADAS}", 4))  # fmt: skip


def _rss_mb(pid: int) -> float | None:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    except OSError:
        return None
    return None


def live_run(frames: list[Path], road: str, road_every: int, seconds: float, port: int) -> dict:
    serve = [sys.executable, str(ROOT / "tests" / "live_server.py"), str(port), "30", str(seconds + 60)]
    camera = subprocess.Popen([*serve, *map(str, frames)], stdout=subprocess.PIPE, text=True)
    assert camera.stdout.readline().strip() == "ready"
    time.sleep(0.3)
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "run"
        command = [sys.executable, "-m", "roadscale", "predict", f"tcp://127.0.0.1:{port}",
                   "--calib", str(CALIB), "--depth-model", str(RTMONO), "--road-source", road,
                   "--road-every", str(road_every), "--outputs", "none", "--end", str(seconds),
                   "-o", str(out)]  # fmt: skip
        started = time.monotonic()
        proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        memory: list[tuple[float, float]] = []
        while proc.poll() is None:
            rss = _rss_mb(proc.pid)
            if rss is not None and (out / "frames.jsonl").is_file():
                memory.append((time.monotonic() - started, rss))
            time.sleep(0.2)
        stdout, stderr = proc.communicate()
        camera.kill()
        if proc.returncode:
            raise SystemExit(f"predict failed: {stderr.strip()[-500:]}")
        rows = list(csv.DictReader(open(out / "calibration.csv")))
    latency = np.array([float(r["latency_ms"]) for r in rows])
    times = np.array([float(r["timestamp"]) for r in rows])
    quarter = max(1, len(rows) // 4)
    rss = np.array([m[1] for m in memory]) if memory else np.array([np.nan])
    return {
        "taken": len(rows),
        "fps": (len(rows) - 1) / max(1e-9, times[-1] - times[0]),
        "dropped": sum(int(r["dropped_before"]) for r in rows[1:]),
        "p50": np.percentile(latency, 50),
        "p95": np.percentile(latency, 95),
        "p95_first": np.percentile(latency[:quarter], 95),
        "p95_last": np.percentile(latency[-quarter:], 95),
        "rss_quarter": rss[len(rss) // 4],
        "rss_end": rss[-1],
        "ok": sum(r["ok"] == "True" for r in rows),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--port", type=int, default=47311)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        frames = []
        for k, path in enumerate(sorted((DRIVE / "image_02" / "data").glob("*.png"))):
            frames.append(Path(tmp) / f"{k:03d}.png")
            Image.fromarray(np.asarray(Image.open(path).convert("RGB"))[:374]).save(frames[-1])
        images = [np.asarray(Image.open(p)) for p in frames]
        bare = bare_network_ms(images)
        print(f"bare torch RT-MonoDepth-S, batches of 4, in memory: {bare:.1f} ms a frame")
        print(f"a 30 frames/s camera, {args.seconds:g} s of stream, tables only")
        print(
            "| road source | road every | frames/s taken | x the bare network's time | dropped | latency "
            "median / p95 ms | p95 first / last quarter | RSS MB at 1/4 / end | frames with a scale |"
        )
        print("| --- | --- | --- | --- | --- | --- | --- | --- | --- |")
        for k, (name, road, every) in enumerate(ROWS):
            r = live_run(frames, road, every, args.seconds, args.port + k)
            ratio = (1e3 / r["fps"]) / bare
            seen = r["taken"] + r["dropped"]
            print(f"| {name} | {every} | {r['fps']:.1f} | {ratio:.2f}x | {r['dropped']} of {seen} | "
                  f"{r['p50']:.0f} / {r['p95']:.0f} | {r['p95_first']:.0f} / {r['p95_last']:.0f} | "
                  f"{r['rss_quarter']:.0f} / {r['rss_end']:.0f} | {r['ok']} of {r['taken']} |")  # fmt: skip


if __name__ == "__main__":
    main()
