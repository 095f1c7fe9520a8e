"""A Rerun recording of a run (issue 28 item 3): `roadscale predict --rerun drive.rrd` on real KITTI
frames in a bag, read back with Rerun's own loader (``rerun.chunk.RrdReader``): the entities, the
frames' timelines, the depth equal to depth/NAME.npy to the bit, the scale series equal
to the table."""

from __future__ import annotations

import csv
from types import SimpleNamespace

import numpy as np
import pytest
from conftest import KITTI_RAW, MODELS, requires_shared
from helpers import assert_one_line_refusal, run_predict
from PIL import Image as PILImage

rr = pytest.importorskip("rerun", reason="the rerun extra (rerun-sdk) is not installed")
pytest.importorskip("rosbags", reason="the ros extra (rosbags) is not installed")

DRIVE = KITTI_RAW / "2011_09_26" / "2011_09_26_drive_0060_sync" / "image_02" / "data"
K_KITTI = np.array([721.5377, 0.0, 609.5593, 0.0, 721.5377, 172.854, 0.0, 0.0, 1.0]).reshape(3, 3)
MODEL = MODELS / "rtmonodepth-s" / "mono_640x192"


def _columns(path):
    """{"entity:Archetype": pyarrow table of its rows on the frames' timelines} of a recording, read
    with Rerun's loader (static chunks, the annotation context and view coordinates, left out)."""
    import pyarrow as pa

    tables: dict[str, list] = {}
    for chunk in rr.chunk.RrdReader(path).store().stream():
        if chunk.is_static:
            continue
        batch = chunk.to_record_batch()
        archetype = next(n for n in batch.schema.names if ":" in n).split(":")[0]
        tables.setdefault(f"{chunk.entity_path}:{archetype}", []).append(pa.Table.from_batches([batch]))
    return {key: pa.concat_tables(t, promote_options="default") for key, t in tables.items()}


@requires_shared
def test_rerun_recording_of_a_bag_holds_the_runs_depth_road_points_plane_and_scale(tmp_path):
    from roadscale.io.bag import write_image_bag

    frames = [np.asarray(PILImage.open(DRIVE / f"{i:010d}.png").convert("RGB")) for i in (0, 1, 2)]
    bag = write_image_bag(tmp_path / "drive", frames, K_KITTI, encoding="jpeg")
    out, rrd = tmp_path / "out", tmp_path / "drive.rrd"
    proc = run_predict(bag, "--depth-model", MODEL, "--output-grid", "network", "--outputs", "depth,road",
                       "--rerun", rrd, "-o", out)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert not list(tmp_path.glob(".drive.rrd.*"))  # written to a temporary file, renamed when closed
    rows = list(csv.DictReader(open(out / "calibration.csv")))
    tables = _columns(rrd)
    for entity in ("/world/camera/image:Pinhole", "/world/camera/image:EncodedImage",
                   "/world/camera/image/depth:DepthImage", "/world/camera/image/road:SegmentationImage",
                   "/world/points:Points3D", "/world/road_plane:Mesh3D", "/calibration/scale:Scalars",
                   "/calibration/pitch_deg:Scalars"):  # fmt: skip
        assert entity in tables, sorted(tables)
        assert sorted(tables[entity].column("frame").to_pylist()) == [0, 1, 2], entity
    # The bag's header stamps as the time timeline (stamps this small are seconds, not dates).
    stamps = tables["/calibration/scale:Scalars"].column("time").cast("int64").to_pylist()
    assert [s / 1e9 for s in sorted(stamps)] == pytest.approx([100.0, 100.1, 100.2])
    depth = tables["/world/camera/image/depth:DepthImage"]
    scales = tables["/calibration/scale:Scalars"]
    for k, row in enumerate(rows):
        at = depth.column("frame").to_pylist().index(k)
        metres = np.frombuffer(bytes(depth.column("DepthImage:buffer")[at].as_py()[0]), "<f4").reshape(
            192, 640
        )
        expected = np.load(out / "depth" / f"drive_{k:06d}.npy")
        valid = np.isfinite(expected) & (expected > 0)
        assert np.array_equal(metres[valid], expected[valid]) and np.all(metres[~valid] == 0)
        scale = scales.column("Scalars:scalars")[scales.column("frame").to_pylist().index(k)].as_py()
        assert scale == pytest.approx([float(row["scale"])], rel=1e-12)
    points = tables["/world/points:Points3D"].column("Points3D:positions")[0].as_py()
    assert len(points) > 3000 and max(p[2] for p in points) <= 80.0
    quad = np.array(tables["/world/road_plane:Mesh3D"].column("Mesh3D:vertex_positions")[0].as_py())
    assert quad.shape == (4, 3) and np.all(quad[:, 1] > 1.0)  # the road, about 1.65 m below the camera

    # A resumed run that computes nothing records each frame's series (its row), no pictures.
    again = tmp_path / "again.rrd"
    proc = run_predict(bag, "--depth-model", MODEL, "--output-grid", "network", "--outputs", "depth,road",
                       "--rerun", again, "--resume", "-o", out)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    tables = _columns(again)
    assert "/world/camera/image/depth:DepthImage" not in tables
    assert sorted(tables["/calibration/scale:Scalars"].column("frame").to_pylist()) == [0, 1, 2]


def test_rerun_refusals_are_one_line_and_write_nothing(tmp_path, capfd):
    from roadscale.cli import main

    image = tmp_path / "frame.png"
    PILImage.fromarray(np.zeros((96, 320, 3), np.uint8)).save(image)
    (tmp_path / "frame.yaml").write_text("width: 320\nheight: 96\nfx: 250\nfy: 250\ncx: 160\ncy: 48\n")
    for args, fragment in [
        (["--rerun", str(tmp_path / "drive.txt")], ".rrd"),
        (["--rerun", str(image)], "frame.png"),
        (["--rerun", str(tmp_path / "drive.rrd"), "--ray", "local"], "not with --ray"),
    ]:
        assert (
            main(["predict", str(image), "--depth-model", "shipped", "-o", str(tmp_path / "out"), *args]) == 2
        )
        assert_one_line_refusal(SimpleNamespace(**capfd.readouterr()._asdict()), fragment)
        assert not (tmp_path / "out").exists() and not (tmp_path / "drive.rrd").exists()
