"""Road sources on the real KITTI frames: ESPNetv2 against the LiDAR ground, the ground detector."""

import numpy as np
import pytest
from conftest import KITTI_RAW, MODELS, ROOT, requires_shared

from roadscale.imaging import resize_nearest
from roadscale.kitti import KittiFrames, lidar_ground, read_split_file

pytestmark = requires_shared
ESPNETV2 = MODELS / "espnetv2" / "espnetv2_s_2.0_city_1024x512.pth"


@pytest.fixture(scope="module")
def drive():
    entries = [e for e in read_split_file(ROOT / "splits" / "shared_frames.txt") if "drive_0060" in e.folder]
    frames = KittiFrames(entries, KITTI_RAW)
    grounds = [lidar_ground(frames.velodyne(i), frames.calibration(i)) for i in range(len(entries))]
    return frames, grounds


def test_espnetv2_finds_the_lidar_road(drive):
    from roadscale.networks.segmentation import ESPNetv2Road

    frames, grounds = drive
    model = ESPNetv2Road(ESPNETV2)
    recall, false_road = [], []
    # Every 4th of drive 0060's 40 frames (10 at 0.3 s each): recall 0.912 there, 0.909 over all 40.
    for i, ground in list(enumerate(grounds))[::4]:
        mask = model.road_mask(frames.image(i))
        assert mask.shape == (375, 1242)
        recall.append(mask[ground.window_mask].mean())
        false_road.append(mask[ground.obstacle_mask].mean())
        assert mask[ground.window_mask].sum() >= 100, f"frame {i}: road visible but not found"
    assert np.mean(recall) >= 0.90
    assert max(false_road) <= 0.05


def test_ground_detector_pixels_are_lidar_ground(drive):
    from roadscale.ground import GroundDetector
    from roadscale.networks import load_depth_model

    frames, grounds = drive
    model = load_depth_model(MODELS / "rtmonodepth-s" / "mono_640x192")
    detector = GroundDetector()
    precision = []
    for i in range(0, len(grounds), 2):
        depth = model.predict_depth(frames.image(i))[0]
        mask = detector.road_mask(depth, frames.calibration(i).K_for(depth.shape))
        assert mask.sum() > 1000
        full = resize_nearest(mask, grounds[i].ground_mask.shape)
        with_lidar = full & (grounds[i].ground_mask | grounds[i].obstacle_mask)
        precision.append((full & grounds[i].ground_mask).sum() / with_lidar.sum())
    assert np.mean(precision) >= 0.90


def test_espnetv2_checkpoint_loads_strictly(tmp_path):
    import torch

    from roadscale.networks import CheckpointError
    from roadscale.networks.segmentation import ESPNetv2Road

    state = torch.load(ESPNETV2, map_location="cpu", weights_only=True)
    assert len(state) == 526
    state.pop("bu_dec_l4.merge_layer.3.bias")
    torch.save(state, tmp_path / "broken.pth")
    with pytest.raises(CheckpointError, match="missing: bu_dec_l4.merge_layer.3.bias"):
        ESPNetv2Road(tmp_path / "broken.pth")


def _object_frame():
    from conftest import KITTI_OBJECT

    from roadscale.kitti import SplitEntry

    frames = KittiFrames([SplitEntry("training", 1)], object_root=KITTI_OBJECT.parent)
    return frames.image(0), lidar_ground(frames.velodyne(0), frames.calibration(0))


def test_espnet_and_adas_find_the_highway():
    from roadscale.networks.segmentation import load_road_model

    image, ground = _object_frame()
    espnet = load_road_model(f"espnet:{MODELS / 'espnet_p_2_q_8.pth'}@312x1024")
    adas_xml = MODELS / "road-segmentation-adas-0001" / "road-segmentation-adas-0001.xml"
    adas = load_road_model(f"adas:{adas_xml}")
    for model, min_recall in ((espnet, 0.9), (adas, 0.9)):
        mask = model.road_mask(image)
        assert mask.shape == image.shape[:2]
        assert mask[ground.window_mask].mean() >= min_recall, model.name
        assert mask[ground.obstacle_mask].mean() <= 0.15, model.name


def test_pinned_download_hashes_match_the_real_weights():
    from roadscale.networks.weights import KNOWN_WEIGHTS, sha256_of

    assert sha256_of(ESPNETV2) == KNOWN_WEIGHTS["espnetv2"].sha256
    assert sha256_of(MODELS / "espnet_p_2_q_8.pth") == KNOWN_WEIGHTS["espnet"].sha256
