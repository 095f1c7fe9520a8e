"""Fuzzing the readers every verb's input goes through: a valid result or a RoadscaleError, nothing else.

The command line turns a ``RoadscaleError`` (and an ``OSError`` while reading) into one line and
exit 2, and anything else into exit 3, an internal error. So each reader here, fed text and bytes
that hypothesis makes from valid files (fields replaced by odd values, nesting, huge numbers, cut
and flipped bytes), must return a result that passes its own checks or raise a ``RoadscaleError``;
any other exception is a bug this test finds. The last test drives the real command line with a
few of the same files for exit 2 or 0, never 3.
"""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from PIL import Image

from roadscale.camera import Camera, read_camera_file
from roadscale.cli import main
from roadscale.errors import RoadscaleError
from roadscale.io.images import probe_image, read_rgb
from roadscale.io.video import check_video_complete, probe_video, write_mp4
from roadscale.odometry import read_speed

FUZZ = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])

FIELDS = {"width": 320, "height": 96, "fx": 200.0, "fy": 200.0, "cx": 159.5, "cy": 47.5, "camera_height": 1.6,
          "pitch_deg": 0.0, "roll_deg": 0.0, "distortion": [0.0, 0.0, 0.0, 0.0, 0.0], "fisheye": False,
          "bonnet_row": 90}  # fmt: skip

_odd_scalars = st.one_of(
    st.integers(), st.integers(min_value=10**300, max_value=10**400), st.floats(allow_nan=True),
    st.text(max_size=12), st.booleans(), st.none(), st.just("1e400"), st.just(".nan"), st.just("-.inf"),
)  # fmt: skip
_odd_values = st.recursive(_odd_scalars, lambda inner: st.lists(inner, max_size=4) | st.dictionaries(
    st.text(max_size=6), inner, max_size=3), max_leaves=12)  # fmt: skip


def _outcome(read, *args, **kwargs):
    """What a reader gives: its result, or None after a RoadscaleError; anything else propagates."""
    try:
        return read(*args, **kwargs)
    except RoadscaleError:
        return None


@FUZZ
@given(changes=st.dictionaries(st.sampled_from([*sorted(FIELDS), "colour", "K", "camera_matrix"]),
                               _odd_values, max_size=4),
       drop=st.sets(st.sampled_from(sorted(FIELDS)), max_size=3),
       form=st.sampled_from(["yaml", "json", "flow"]))  # fmt: skip
def test_camera_files_with_odd_fields(tmp_path, changes, drop, form):
    fields = {k: v for k, v in {**FIELDS, **changes}.items() if k not in drop}
    if form == "json":
        text = json.dumps(fields, default=str)
    elif form == "flow":
        text = "{" + ", ".join(f"{k}: {json.dumps(v, default=str)}" for k, v in fields.items()) + "}"
    else:
        text = "".join(f"{k}: {json.dumps(v, default=str)}\n" for k, v in fields.items())
    path = tmp_path / "cam.yaml"
    path.write_text(text)
    camera = _outcome(read_camera_file, path, image_size=(96, 320))
    assert camera is None or isinstance(camera, Camera) and np.all(np.isfinite(camera.K))


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.binary(max_size=600), depth=st.sampled_from([0, 2, 40, 900, 5000]), cut=st.floats(0, 1))
def test_camera_files_as_bytes_nesting_and_cuts(tmp_path, data, depth, cut):
    base = "".join(f"{k}: {json.dumps(v)}\n" for k, v in FIELDS.items())
    texts = [data, ("a: " + "[" * depth + "]" * depth + "\n").encode(), base.encode()[: int(len(base) * cut)]]
    for k, text in enumerate(texts):
        for name in (f"c{k}.yaml", f"c{k}.xml", f"c{k}.txt", f"c{k}.json"):
            path = tmp_path / name
            path.write_bytes(text)
            camera = _outcome(read_camera_file, path, image_size=(96, 320))
            assert camera is None or isinstance(camera, Camera)


_cells = st.one_of(st.floats(allow_nan=True), st.integers(-(10**400), 10**400), st.text(max_size=8),
                   st.just(""), st.just("1,5"))  # fmt: skip


@FUZZ
@given(header=st.sampled_from(["time,speed", "time;speed", "time\tspeed", "time,speed_kmh", "t,v", ""]),
       rows=st.lists(st.tuples(_cells, _cells), max_size=8), extra=st.binary(max_size=40))  # fmt: skip
def test_speed_files(tmp_path, header, rows, extra):
    sep = ";" if ";" in header else "\t" if "\t" in header else ","
    text = header + "\n" + "".join(f"{a}{sep}{b}\n" for a, b in rows)
    path = tmp_path / "speed.csv"
    path.write_bytes(text.encode(errors="replace") + extra)
    track = _outcome(read_speed, path)
    if track is not None:
        assert np.all(np.isfinite(track.times)) and np.all(np.diff(track.times) > 0)
        assert np.all(np.isfinite(track.speeds)) and np.all(track.speeds >= 0)


def _image_bytes(kind: str) -> bytes:
    buffer = io.BytesIO()
    rng = np.random.default_rng(0)
    Image.fromarray(rng.integers(0, 255, (40, 60, 3), dtype=np.uint8)).save(buffer, format=kind)
    return buffer.getvalue()


IMAGES = {kind: _image_bytes(kind) for kind in ("PNG", "JPEG", "BMP", "TIFF", "WEBP")}


@FUZZ
@given(kind=st.sampled_from(sorted(IMAGES)), cut=st.floats(0, 1),
       flips=st.lists(st.tuples(st.integers(0, 10**6), st.integers(0, 255)), max_size=6))  # fmt: skip
def test_image_headers_cut_and_flipped(tmp_path, kind, cut, flips):
    data = bytearray(IMAGES[kind][: max(1, int(len(IMAGES[kind]) * cut))])
    for position, value in flips:
        data[position % len(data)] = value
    path = tmp_path / f"frame.{kind.lower()}"
    path.write_bytes(bytes(data))
    size = _outcome(probe_image, path)
    rgb = _outcome(read_rgb, path)
    assert size is None or min(size) >= 32
    assert rgb is None or rgb.dtype == np.uint8 and rgb.ndim == 3 and min(rgb.shape[:2]) >= 32


@pytest.fixture(scope="module")
def video_bytes(tmp_path_factory) -> bytes:
    path = tmp_path_factory.mktemp("video") / "drive.mp4"
    rng = np.random.default_rng(1)
    write_mp4(path, [rng.integers(0, 255, (64, 96, 3), dtype=np.uint8) for _ in range(6)], fps=10.0)
    return path.read_bytes()


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(cut=st.floats(0, 1), flips=st.lists(st.tuples(st.integers(0, 10**6), st.integers(0, 255)), max_size=4),
       suffix=st.sampled_from([".mp4", ".mkv", ".mov"]))  # fmt: skip
def test_video_headers_cut_and_flipped(tmp_path, video_bytes, cut, flips, suffix):
    data = bytearray(video_bytes[: max(1, int(len(video_bytes) * cut))])
    for position, value in flips:
        data[position % len(data)] = value
    path = tmp_path / f"drive{suffix}"
    path.write_bytes(bytes(data))
    info = _outcome(probe_video, path)
    assert info is None or min(info.height, info.width) >= 32 and info.fps > 0
    if info is not None:
        _outcome(check_video_complete, path)


def test_the_command_line_gives_exit_2_or_0_on_fuzzed_camera_files(tmp_path, capfd):
    frame = tmp_path / "frame.png"
    Image.fromarray(np.random.default_rng(2).integers(0, 255, (96, 320, 3), dtype=np.uint8)).save(frame)
    texts = ["fx: " + "9" * 5000, "a: " + "[" * 5000, "width: 320\nheight: 96\nfx: .nan\nfy: 1\ncx: 1\n",
             json.dumps({**FIELDS, "camera_height": 10**400}, default=str), "\x00\xff" * 40]  # fmt: skip
    for k, text in enumerate(texts):
        camera = tmp_path / f"cam{k}.yaml"
        camera.write_text(text, errors="surrogateescape")
        code = main(["predict", str(frame), "--depth-model", "shipped", "--camera", str(camera), "-o",
                     str(tmp_path / f"out{k}")])  # fmt: skip
        err = capfd.readouterr().err
        assert code == 2 and err.count("\n") == 1 and "internal error" not in err, err
        assert not (tmp_path / f"out{k}").exists()
    assert Path(frame).is_file()
