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
