"""Frame in, metres out (issue 27 item 4): ``roadscale.MetricDepthStream`` on real KITTI frames of drive
0060 with KITTI's network: every frame as the pipeline gives it, the road every Nth frame across
calls, a held road that fails looked at again, the sequence scale; bad input in one line."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import KITTI_RAW, MODELS, requires_shared
from PIL import Image

import roadscale
from roadscale.camera import Camera
from roadscale.errors import InputError

DRIVE = KITTI_RAW / "2011_09_26" / "2011_09_26_drive_0060_sync" / "image_02" / "data"
MODEL = MODELS / "rtmonodepth-s" / "mono_640x192"
K = np.array([[721.5377, 0.0, 609.5593], [0.0, 721.5377, 172.854], [0.0, 0.0, 1.0]])


@requires_shared
def test_the_stream_gives_the_pipeline_s_metres_and_runs_the_road_every_nth_frame():
    from roadscale.pipeline import MetricDepthPipeline

    frames = [np.asarray(Image.open(DRIVE / f"{i:010d}.png").convert("RGB")) for i in range(9)]
    camera = Camera.from_K(K, frames[0].shape[:2], camera_height=1.65)
    every = roadscale.MetricDepthStream(camera, MODEL)
    pipeline = MetricDepthPipeline(every.pipeline.depth_model, every.pipeline.road_source, camera,
                                   calibrator=every.pipeline.calibrator)  # fmt: skip
    own = [every(rgb, timestamp=k / 10) for k, rgb in enumerate(frames)]
    for frame, rgb in zip(own, frames, strict=True):
        alone = pipeline.run([rgb])[0]
        assert frame.road_ran and frame.ok and frame.scale == alone.calibration.scale
        assert np.array_equal(frame.metric_depth, alone.metric_depth, equal_nan=True)
    assert own[3].timestamp == 0.3 and own[3].index == 3
    assert frame.metric_depth_at_input().shape == frames[0].shape[:2]
    assert np.isfinite(own[-1].fused_scale) and own[-1].fused_low < own[-1].fused_scale < own[-1].fused_high

    fourth = roadscale.MetricDepthStream(camera, MODEL, road_every=4)
    held = [fourth(rgb) for rgb in frames]
    assert [f.road_ran for f in held] == [True, False, False, False, True, False, False, False, True]
    for a, b in zip(held, own, strict=True):  # the bound for --road-every: 2% on the worst frame
        assert a.ok and abs(a.scale / b.scale - 1) < 0.02
    assert np.array_equal(held[1].result.road_mask, held[0].result.road_mask)

    # A held road that fails (a blank frame between) is looked at again on the next frame.
    fourth.reset()
    out = [fourth(frames[0]), fourth(np.zeros_like(frames[0])), fourth(frames[2])]
    assert [f.road_ran for f in out] == [True, False, True]
    assert not out[1].ok and out[1].reason == "blank_image" and out[1].metric_depth is None
    assert np.isfinite(out[1].fused_scale)  # the sequence scale carries over the frame without one


def test_stream_bad_input_is_one_line():
    camera = Camera(250.0, 250.0, 159.5, 47.5, 320, 96)
    with pytest.raises(InputError, match="camera must be a roadscale.Camera"):
        roadscale.MetricDepthStream("cam.yaml")
    with pytest.raises(InputError, match="road_every"):
        roadscale.MetricDepthStream(camera, road_every=0)
    stream = roadscale.MetricDepthStream(camera)  # the shipped network
    with pytest.raises(InputError, match="image is 640x480"):
        stream(np.zeros((480, 640, 3), np.uint8))
    frame = stream(np.full((96, 320, 3), 120, np.uint8))
    assert frame.index == 0 and frame.road_ran
