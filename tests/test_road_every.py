"""--road-every N: the road source on every Nth frame of a sequence, the frames between on its mask."""

import csv
import hashlib

import numpy as np
from conftest import KITTI_RAW, MODELS, requires_shared
from helpers import run_predict

from roadscale.pipeline import road_schedule


def test_the_schedule_restarts_with_each_sequence_and_depends_on_the_batch_alone():
    assert road_schedule(["a"] * 4, 1) == [True] * 4
    assert road_schedule(["a", "a", "a", "a", "b", "b"], 2) == [True, False, True, False, True, False]
    assert road_schedule(["a", "b", "b", "b"], 4) == [True, True, False, False]


@requires_shared
def test_road_every_four_reuses_the_mask_and_keeps_the_scale(tmp_path):
    drive = KITTI_RAW / "2011_09_26" / "2011_09_26_drive_0060_sync" / "image_02" / "data"
    frames = [drive / f"{i:010d}.png" for i in range(8)]
    adas = MODELS / "road-segmentation-adas-0001" / "road-segmentation-adas-0001.xml"
    common = ["--calib", KITTI_RAW / "2011_09_26" / "calib_cam_to_cam.txt", "--depth-model",
              MODELS / "rtmonodepth-s" / "mono_640x192", "--road-source", f"adas:{adas}",
              "--outputs", "road"]  # fmt: skip
    scales = {}
    for every in (1, 4):
        out = tmp_path / f"every{every}"
        proc = run_predict(*frames, *common, "--road-every", str(every), "-o", out)
        assert proc.returncode == 0, proc.stderr
        scales[every] = np.array([float(r["scale"]) for r in csv.DictReader(open(out / "calibration.csv"))])
        masks = [hashlib.sha256((out / "road" / f"{f.stem}.png").read_bytes()).hexdigest() for f in frames]
        if every == 4:  # frames 1-3 and 5-7 take the masks of frames 0 and 4
            assert masks[1:4] == [masks[0]] * 3 and masks[5:] == [masks[4]] * 3 and masks[0] != masks[4]
        else:
            assert len(set(masks)) == 8
    # Each frame still calibrated on its own depth: the scales move, by little (on all 40 frames:
    # median 0.04%, worst 0.5%).
    change = np.abs(scales[4] / scales[1] - 1)
    assert np.median(change) < 0.005 and change.max() < 0.02 and change.max() > 0


def test_road_every_auto_takes_n_by_the_road_source_and_bad_values_are_one_line(tmp_path, capfd):
    from helpers import assert_one_line_refusal

    from roadscale.cli import main
    from roadscale.road_spec import RoadEvery, RoadSpec, parse_road_every

    assert parse_road_every("auto", RoadSpec("adas", tmp_path)) == RoadEvery(4, auto=True)
    assert parse_road_every("auto", RoadSpec("ground")) == RoadEvery(1, auto=True)
    assert parse_road_every("8", RoadSpec("ground")) == RoadEvery(8)
    for bad in ("fast", "0", "1001", "2.5"):
        image = tmp_path / "none.png"
        assert (
            main(
                [
                    "predict",
                    str(image),
                    "--depth-model",
                    "shipped",
                    "--road-every",
                    bad,
                    "-o",
                    str(tmp_path / "o"),
                ]
            )
            == 2
        )
        assert_one_line_refusal(
            capfd.readouterr(), "--road-every must be a whole number of frames from 1 to 1000, or auto"
        )
    assert not (tmp_path / "o").exists()


@requires_shared
def test_road_every_auto_finds_the_road_again_after_a_cut():
    from roadscale.camera import read_camera_file
    from roadscale.io import read_rgb
    from roadscale.networks import load_depth_model
    from roadscale.pipeline import MetricDepthPipeline
    from roadscale.road_sources import road_source_from_spec

    drives = KITTI_RAW / "2011_09_26"
    adas = MODELS / "road-segmentation-adas-0001" / "road-segmentation-adas-0001.xml"
    model = load_depth_model(MODELS / "rtmonodepth-s" / "mono_640x192")
    pipeline = MetricDepthPipeline(
        model, road_source_from_spec(f"adas:{adas}"), read_camera_file(drives / "calib_cam_to_cam.txt")
    )
    # Two frames of drive 0060, then a cut to drive 0023: one batch, the road run on its first frame.
    paths = [
        drives / f"2011_09_26_drive_00{d}_sync" / "image_02" / "data" / f"{i:010d}.png"
        for d, i in ((60, 0), (60, 1), (23, 0), (23, 1))
    ]
    images = [read_rgb(p) for p in paths]
    every = pipeline.run(images)
    schedule = road_schedule(["drive"] * 4, 4)
    held = pipeline.run_prepared(pipeline.prepare_batch(images, schedule))
    auto = pipeline.run_prepared(pipeline.prepare_batch(images, schedule, refind=True))
    # After the cut the held mask moves the scale; auto finds each frame's own road there, as
    # every-frame segmentation does, and keeps the held one where the scene is the same.
    scale = {
        name: np.array([r.calibration.scale for r in results])
        for name, results in (("every", every), ("held", held), ("auto", auto))
    }
    assert np.abs(scale["held"][2:] / scale["every"][2:] - 1).max() > 0.005
    assert pipeline.roads_found_again == 1  # on frame 2; frame 3 holds the road frame 2 found
    assert np.array_equal(auto[2].road_mask, every[2].road_mask) and scale["auto"][2] == scale["every"][2]
    assert np.array_equal(auto[3].road_mask, auto[2].road_mask)
    assert abs(scale["auto"][3] / scale["every"][3] - 1) < 0.005  # held: 3.9% off
    assert np.array_equal(auto[1].road_mask, held[1].road_mask) and scale["auto"][1] == scale["held"][1]
