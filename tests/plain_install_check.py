"""The README's plain install (no extras): every module imports, every expected error is one line.

Run with the Python of an environment installed as the README's first command installs it
(``pip install torch==2.13.0 -e .``): ``.venv/bin/python tests/plain_install_check.py``. It needs
nothing but the standard library and roadscale's own dependencies, so ``.ci/run`` runs it in that
environment before the test extras go in, and ``tests/test_plain_install.py`` runs it with every
package outside roadscale's dependencies hidden (``hide_packages``), in any environment.

Each case runs the real command line in a process of its own and must exit with the code given
and print exactly one line on stderr that starts with ``error:`` and holds the fragment given
(no traceback, no "internal error"). Exit 0 on success; 1 with one line per failed case.
"""

from __future__ import annotations

import importlib
import os
import pkgutil
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

#: (id, arguments, exit code, fragment of the one error line); @TMP is a scratch folder,
#: @IMG a 96x320 image, @CAM a camera file with a typo, @GOODCAM a valid one.
CASES = [
    ("camera-file-typo", ["predict", "@IMG", "--depth-model", "shipped", "--camera", "@CAM", "-o", "@TMP/o1"],
     2, "fxx"),
    ("no-such-depth-model", ["predict", "@IMG", "--depth-model", "/nonexistent", "-o", "@TMP/o2"], 2,
     "/nonexistent"),
    ("framing-bogus", ["predict", "@IMG", "--depth-model", "shipped", "--framing", "bogus", "-o", "@TMP/o3"],
     2, "--framing"),
    ("every-zero", ["predict", "@IMG", "--depth-model", "shipped", "--every", "0", "-o", "@TMP/o4"], 2,
     "--every"),
    ("road-every-zero", ["predict", "@IMG", "--depth-model", "shipped", "--road-every", "0",
                         "-o", "@TMP/o4r"], 2, "--road-every"),
    ("calibration-bogus", ["predict", "@IMG", "--depth-model", "shipped", "--calibration", "shift",
                           "-o", "@TMP/o4c"], 2, "--calibration"),
    ("adas-without-openvino", ["predict", "@IMG", "--depth-model", "shipped", "--camera", "@GOODCAM",
                               "--road-source", "adas:@TMP/model.xml", "-o", "@TMP/o5"], 2, "adas"),
    ("onnx-backend-missing", ["predict", "@IMG", "--depth-model", "shipped", "--camera", "@GOODCAM",
                              "--backend", "onnx", "-o", "@TMP/o6"], 2, "onnx"),
    ("export-onnx-missing", ["export-onnx", "--depth-model", "shipped", "-o", "@TMP/m.onnx"], 2, "onnx"),
    ("ray-missing", ["predict", "@IMG", "--depth-model", "shipped", "--camera", "@GOODCAM", "--ray", "local",
                     "-o", "@TMP/o7"], 2, "ray"),
    ("segformer-missing", ["predict", "@IMG", "--depth-model", "shipped", "--camera", "@GOODCAM",
                           "--road-source", "segformer:@TMP", "-o", "@TMP/o8"], 2, "transformers"),
    ("bag-without-rosbags", ["predict", "@TMP/drive.bag", "--depth-model", "shipped", "-o", "@TMP/o10"], 2,
     "roadscale[ros]"),
    ("mcap-out-without-rosbags", ["predict", "@IMG", "--depth-model", "shipped", "--mcap-out", "@TMP/d.mcap",
                                  "-o", "@TMP/o11"], 2, "roadscale[ros]"),
    ("rerun-without-rerun-sdk", ["predict", "@IMG", "--depth-model", "shipped", "--rerun", "@TMP/d.rrd",
                                 "-o", "@TMP/o12"], 2, "roadscale[rerun]"),
    ("height-bag-without-rosbags", ["calibrate-height", "@TMP/drive.bag", "--depth-model", "shipped"], 2,
     "roadscale[ros]"),
    ("height-gpx-one-point", ["calibrate-height", "@IMG", "--speed", "@TMP/one.gpx", "--depth-model",
                              "shipped"], 2, "1 track point(s)"),
    ("no-such-input", ["predict", "@TMP/none.png", "--depth-model", "shipped", "-o", "@TMP/o9"], 2,
     "none.png"),
    ("unknown-option", ["predict", "--colour", "red"], 2, "--colour"),
    ("calibrate-bad-depth", ["calibrate", "@CAM", "--road-mask", "@IMG", "--intrinsics", "1,1,1,1"], 2,
     "cam.yaml"),
    ("height-missing-speed", ["calibrate-height", "@IMG", "--speed", "@TMP/speed.csv", "--depth-model",
                              "shipped"], 2, "speed.csv"),
    ("evaluate-no-split", ["evaluate", "--split", "@TMP/split.txt", "--kitti-root", "@TMP", "--depth-model",
                           "shipped", "--out", "@TMP/e"], 2, "split.txt"),
    ("synth-bad-seeds", ["synth", "--out", "@TMP/s", "--seeds", "x-y"], 2, "--seeds"),
    ("train-no-config", ["train", "--config", "@TMP/none.json"], 2, "none.json"),
    ("adapt-no-pose-network", ["adapt", "@IMG", "--depth-model", "shipped", "-o", "@TMP/a1"], 2,
     "--pose-warmup"),
    ("live-stream-nothing-serves", ["predict", "tcp://127.0.0.1:9", "--intrinsics", "200,200,160,48",
                                    "--depth-model", "shipped", "-o", "@TMP/o13"], 2, "connection refused"),
    ("adapt-bag-without-rosbags", ["adapt", "@TMP/drive.bag", "--depth-model", "shipped",
                                   "--pose-warmup", "1", "-o", "@TMP/a2"], 2, "roadscale[ros]"),
]  # fmt: skip


def import_every_module() -> list[str]:
    """Import each module of the package; the failures, one line each."""
    import roadscale

    failures = []
    for info in pkgutil.walk_packages(roadscale.__path__, "roadscale."):
        if info.name.endswith("__main__"):
            continue
        try:
            importlib.import_module(info.name)
        except Exception as exc:  # noqa: BLE001 (each failure is reported, whatever it is)
            failures.append(f"import {info.name}: {exc.__class__.__name__}: {exc}")
    return failures


#: What the command line's start-up and the numpy core must not load: seconds of import for torch,
#: tenths for the others, paid by every verb's error path and every ``--help``.
HEAVY_AT_START = ("torch", "cv2", "av", "matplotlib", "openvino", "onnxruntime", "ray", "rosbags", "rerun")
START_MODULES = ("roadscale.cli", "roadscale.geometry", "roadscale.plane", "roadscale.calibration",
                 "roadscale.metrics", "roadscale.camera")  # fmt: skip


def check_start_up(env: dict[str, str] | None = None) -> list[str]:
    """Each of START_MODULES imported in a fresh process loads none of HEAVY_AT_START."""
    failures = []
    for module in START_MODULES:
        probe = f"import sys, {module}; print(','.join(m for m in {HEAVY_AT_START!r} if m in sys.modules))"
        proc = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, env=env)
        loaded = proc.stdout.strip()
        if proc.returncode or loaded:
            failures.append(f"import {module} loads {loaded or proc.stderr.strip()[-200:]}")
    return failures


def _workspace(root: Path) -> dict[str, str]:
    import numpy as np
    from PIL import Image

    rows = np.linspace(60, 200, 96, dtype=np.uint8)[:, None, None]
    image = np.broadcast_to(rows, (96, 320, 3)).copy()
    image[48:, :, 1] = 90  # not blank: a sky gradient over a grey ground
    Image.fromarray(image).save(root / "frame.png")
    (root / "cam.yaml").write_text("width: 320\nheight: 96\nfxx: 200\nfy: 200\ncx: 160\ncy: 48\n")
    (root / "good.yaml").write_text("width: 320\nheight: 96\nfx: 200\nfy: 200\ncx: 160\ncy: 48\n")
    (root / "model.xml").write_text("<net/>")
    (root / "drive.bag").write_bytes(b"#ROSBAG V2.0\n")
    (root / "config.json").write_text("{}")
    (root / "one.gpx").write_text(
        '<gpx><trk><trkseg><trkpt lat="0" lon="0"><time>2026-01-01T00:00:00Z</time>'
        "</trkpt></trkseg></trk></gpx>"
    )
    return {"@TMP": str(root), "@IMG": str(root / "frame.png"), "@CAM": str(root / "cam.yaml"),
            "@GOODCAM": str(root / "good.yaml")}  # fmt: skip


def _expand(argument: str, names: dict[str, str]) -> str:
    for key in sorted(names, key=len, reverse=True):
        argument = argument.replace(key, names[key])
    return argument


def run_cases(env: dict[str, str] | None = None) -> list[str]:
    """Each CLI case in a process of its own; the failures, one line each."""
    with tempfile.TemporaryDirectory(prefix="roadscale-plain-") as tmp:
        names = _workspace(Path(tmp))

        def run_case(case) -> str | None:
            case_id, arguments, code, fragment = case
            argv = [sys.executable, "-m", "roadscale", *(_expand(a, names) for a in arguments)]
            proc = subprocess.run(
                argv, capture_output=True, text=True, timeout=300, env=env, stdin=subprocess.DEVNULL
            )
            lines = [line for line in proc.stderr.splitlines() if line.strip()]
            errors = [line for line in lines if line.startswith("error:")]
            fine = (
                proc.returncode == code
                and len(errors) == 1
                and fragment in errors[0]
                and "Traceback" not in proc.stderr
                and "internal error" not in proc.stderr
            )
            if fine:
                return None
            shown = " | ".join(lines[-3:])[:400]
            return f"{case_id}: exit {proc.returncode} (wanted {code}), stderr: {shown}"

        # The cases share nothing but the read-only workspace (each writes under its own name).
        with ThreadPoolExecutor(max_workers=2) as pool:
            return [failure for failure in pool.map(run_case, CASES) if failure]


def main() -> int:
    failures = import_every_module() + check_start_up(dict(os.environ)) + run_cases(dict(os.environ))
    for line in failures:
        print(f"plain install: {line}")
    print(f"plain install: {len(CASES)} command-line cases and every module checked, {len(failures)} failed")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
