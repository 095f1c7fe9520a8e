"""docs/img/framing.png: the windows the framings show a network on the four benchmark cameras.

Renders the first frame of each camera of ``benchmarks/cameras.py`` (same seeds) and draws the
crop window of the shipped 64x192 network (its ``auto`` framing), the focal window of a 640x192
KITTI network (its ``auto``: what a training image would span at this camera's focal length;
beyond the image it is black padding), the horizon row from K and the mounting pitch, and the
row of the level road 10 m ahead (the crop keeps it in view).

    python scripts/framing_figure.py [-o docs/img/framing.png]
"""

from __future__ import annotations

import argparse
import io
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
from cameras import CAMERAS  # noqa: E402

from roadscale.camera import Framing  # noqa: E402
from roadscale.io import write_bytes  # noqa: E402
from roadscale.synth import SynthWorld  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-o", "--out", type=Path, default=Path("docs/img/framing.png"))
    args = parser.parse_args()
    fig, axes = plt.subplots(2, 2, figsize=(13, 6.5))
    for k, ((name, camera), ax) in enumerate(zip(CAMERAS.items(), axes.ravel(), strict=True)):
        world = SynthWorld(seed=320 + k, camera_height=camera.camera_height, mount_pitch_deg=camera.pitch_deg)
        rgb = world.render(0, camera.size, camera.K, lidar=False).rgb
        view = Framing((64, 192), "crop").view(camera)
        focal = Framing((192, 640), "focal").view(camera)
        ax.imshow(rgb)
        ax.add_patch(plt.Rectangle((view.left - 0.5, view.top - 0.5), view.width, view.height,
                                   fill=False, color="lime", lw=2, label="crop window (64x192)"))  # fmt: skip
        ax.add_patch(plt.Rectangle((focal.left - 0.5, focal.top - 0.5), focal.width, focal.height,
                                   fill=False, color="magenta", lw=2, ls="--",
                                   label="focal window (640x192)"))  # fmt: skip
        ax.set_xlim(min(0, focal.left) - 0.5, max(camera.width, focal.left + focal.width) - 0.5)
        ax.set_ylim(max(camera.height, focal.top + focal.height) - 0.5, min(0, focal.top) - 0.5)
        ax.axhline(camera.horizon_row(), color="cyan", ls="--", lw=1.2, label="horizon (K, pitch)")
        ax.axhline(camera.road_row(10.0), color="orange", ls=":", lw=1.5, label="level road 10 m ahead")
        ax.set_title(name, fontsize=10)
        ax.set_xticks([])
        ax.set_yticks([])
    axes[0, 0].legend(loc="lower left", fontsize=8)
    fig.suptitle(
        "crop: the network's aspect, horizon half-way; focal: the training focal length "
        "(a narrow lens shown smaller, black around it)"
    )
    fig.tight_layout()
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=80)
    write_bytes(args.out, buffer.getvalue())
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
