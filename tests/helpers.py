"""Small helpers shared by the tests."""

import numpy as np

from roadscale.synth.plane_points import noisy_plane_points


def noisy_plane(n=5000, outlier_ratio=0.3, sigma=0.02, offset=1.65, pitch=1.2, roll=1.6, rng=None):
    return noisy_plane_points(n, outlier_ratio, sigma, offset, pitch, roll, rng)


def angle_deg(a, b):
    """Angle between two directions, ignoring their sign, in degrees."""
    a = a / np.linalg.norm(a)
    b = b / np.linalg.norm(b)
    return float(np.degrees(np.arccos(np.clip(abs(a @ b), -1.0, 1.0))))


def tree_digests(root):
    """{relative path: SHA-256 of the file, or "dir"} of everything under ``root``."""
    import hashlib

    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest() if p.is_file() else "dir"
        for p in sorted(root.rglob("*"))
    }


def assert_one_line_refusal(captured, fragment):
    """A refused command's output (pytest's capfd): one ``error:`` line with ``fragment``, no traceback."""
    lines = captured.err.strip().splitlines()
    assert "Traceback" not in captured.err + captured.out
    assert len(lines) == 1 and lines[0].startswith("error: "), captured.err
    assert fragment in lines[0], lines[0]
    assert "internal error" not in lines[0]


def run_predict(*args, timeout=300):
    """``roadscale predict ARGS`` in a process of its own (arguments may be paths)."""
    import subprocess
    import sys

    command = [sys.executable, "-m", "roadscale", "predict", *map(str, args)]
    return subprocess.run(command, capture_output=True, text=True, timeout=timeout)
