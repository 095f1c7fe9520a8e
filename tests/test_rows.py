"""The declared evaluation rows: DNet's scale recovery as a row, and adding a row is one declaration."""

import numpy as np
import pytest

from roadscale.calibration import Calibration
from roadscale.calibration.dnet import DNetScale, dnet_normals
from roadscale.evaluation import EvalConfig, FrameInputs, evaluate_frames
from roadscale.evaluation.rows import DEMO_ROWS, PAPER_ROWS, ROAD, Row
from roadscale.geometry import pixel_rays
from roadscale.synth import plane_scene


def test_dnet_normals_of_a_tilted_plane_are_its_normal():
    K = np.array([[300.0, 0, 160], [0, 300.0, 48], [0, 0, 1]])
    n = np.array([0.05, 0.99, 0.1])
    n /= np.linalg.norm(n)
    rays = pixel_rays(K, (96, 320))
    with np.errstate(divide="ignore"):
        depth = 1.6 / (rays @ n)  # every pixel on n . p = 1.6
    depth[depth <= 0] = np.nan
    normals = dnet_normals(rays * depth[..., None])
    good = np.isfinite(normals).all(-1) & (depth[1:-1, 1:-1] > 0)
    assert good.sum() > 1000
    cos = np.abs(normals[good] @ n)
    assert np.min(cos) > 1 - 1e-9


@pytest.mark.parametrize("scale", [0.05, 1.0, 30.0])
def test_dnet_recovers_the_scale_of_a_road_scene(scale):
    scene = plane_scene(camera_height=1.65, pitch_deg=0.5, roll_deg=-0.3, seed=4)
    cal = DNetScale(camera_height=1.65).estimate(
        __import__("roadscale").Frame(depth=scene.depth / scale, K=scene.K)
    )
    assert cal.ok and cal.num_points > 1000
    assert cal.scale == pytest.approx(scale, rel=0.01)


def test_dnet_fails_without_ground():
    K = np.array([[300.0, 0, 160], [0, 300.0, 48], [0, 0, 1]])
    wall = np.full((96, 320), 10.0)  # a fronto-parallel wall: no level surface
    cal = DNetScale().estimate(__import__("roadscale").Frame(depth=wall, K=K))
    assert not cal.ok and cal.reason == "too_few_points"


def test_both_row_lists_hold_dnet_and_the_paper_rows():
    for rows in (PAPER_ROWS, DEMO_ROWS):
        keys = [r.key for r in rows]
        assert {"raw", "gt_single_test", "fixed_plane", "road", "dnet", "gt_median"} <= set(keys)
        assert len(keys) == len(set(keys))


class _Half:
    """A made-up method: half the GT median scale (to show a row is one declaration)."""

    name = "half"

    def estimate(self, frame):
        from roadscale.calibration import GTMedianScale

        return Calibration(scale=GTMedianScale().estimate(frame).scale / 2, ok=True, method=self.name)


def test_a_new_row_is_one_declaration():
    scene = plane_scene(seed=1)
    gt = scene.depth.copy()

    def load(i):
        return FrameInputs(name=f"f{i}", sequence="s", depth=scene.depth / 7.0, K=scene.K, gt_depth=gt,
                           road_masks={ROAD: scene.road_mask})  # fmt: skip

    rows = (*PAPER_ROWS, Row("half", "half the GT median", "method", lambda config: _Half(), road=None))
    config = EvalConfig(distances=(), laterals=())
    result = evaluate_frames(["f0", "f1"], load, config, rows=rows)
    assert list(result.rows)[-1] == "half" and result.rows["half"].label == "half the GT median"
    assert result.rows["gt_median"].errors.abs_rel == pytest.approx(0.0, abs=1e-6)  # float32 pixels
    assert result.rows["half"].errors.abs_rel == pytest.approx(0.5, rel=1e-6)
    assert result.frames[0].method_scale("half") == pytest.approx(3.5)
    assert result.per_frame_rows()[0]["half_scale"] == pytest.approx(3.5)  # the CSV's column
    assert result.rows["dnet"].frames_used == 2
