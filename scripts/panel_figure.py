"""docs/img/depth_panel.png: one frame of `predict --video-out` (a synthetic drive, the shipped network).

python scripts/panel_figure.py [-o docs/img/depth_panel.png]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from roadscale.camera import Camera
from roadscale.geometry import intrinsics_from_normalized
from roadscale.geometry.intrinsics import MONODEPTH2_KITTI_K_NORMALIZED
from roadscale.io import write_png
from roadscale.io.depth_panel import depth_panel
from roadscale.pipeline import MetricDepthPipeline
from roadscale.pretrained import load_shipped_depth_model
from roadscale.road_sources import road_source_from_spec
from roadscale.synth import SynthWorld


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-o", "--out", type=Path, default=Path("docs/img/depth_panel.png"))
    args = parser.parse_args()
    K = intrinsics_from_normalized(MONODEPTH2_KITTI_K_NORMALIZED, (192, 640))
    rgb = SynthWorld(seed=300).render(40, (192, 640), K, lidar=False).rgb
    pipeline = MetricDepthPipeline(
        load_shipped_depth_model(), road_source_from_spec("ground"), Camera.from_K(K, (192, 640))
    )
    result = pipeline.run([rgb])[0]
    cal = result.calibration
    panel = depth_panel(result.image, result.metric_depth, result.relative_depth, "4.00 s", cal.scale,
                        cal.pitch_deg, cal.roll_deg, str(cal.reason))  # fmt: skip
    write_png(args.out, panel)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
