"""CPU milliseconds per frame to frame an image for a 640x192 network: crop against focal.

For three sensor sizes of other rigs (random pixels; the cost does not depend on them): the
network's input built from the image by ``FramedView.window`` and ``to_grid`` (the image part
resized onto its rectangle of the grid), for ``--framing crop`` and ``focal``; and, as the peer,
the focal window built whole with its black padding and resized (what the first focal framing
did), to show what resizing only the image part saves.

    python benchmarks/framing_speed.py [--repeats 20]
"""

from __future__ import annotations

import argparse

import numpy as np
from PIL import Image
from timing import median_ms

from roadscale.camera import Camera, Framing

CAMERAS = {
    "1600x900, f 1266": Camera(1266.0, 1266.0, 799.5, 449.5, 1600, 900),
    "1936x1216, f 2170": Camera(2170.0, 2170.0, 967.5, 607.5, 1936, 1216),
    "2464x2056, f 3894": Camera(3894.0, 3894.0, 1231.5, 1027.5, 2464, 2056),
}


def padded_window(view, image: np.ndarray) -> np.ndarray:
    """The whole focal window at input resolution, black where it is not image."""
    out = np.zeros((view.height, view.width, 3), dtype=np.uint8)
    r0, r1, c0, c1 = view.part
    out[r0 - view.top : r1 - view.top, c0 - view.left : c1 - view.left] = image[r0:r1, c0:c1]
    return out


def resize_whole(view, image: np.ndarray) -> Image.Image:
    return Image.fromarray(padded_window(view, image)).resize(view.grid[::-1], Image.Resampling.LANCZOS)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=20)
    args = parser.parse_args()
    print("| camera | crop ms | focal ms | focal, whole padded window resized ms | focal / crop | saved |")
    print("| --- | --- | --- | --- | --- | --- |")
    for name, camera in CAMERAS.items():
        image = np.random.default_rng(0).integers(0, 256, (camera.height, camera.width, 3), dtype=np.uint8)
        crop, focal = (Framing((192, 640), mode).view(camera) for mode in ("crop", "focal"))
        crop_ms, focal_ms = (median_ms(lambda v=view: v.to_grid(v.window(image)), args.repeats)  # noqa: B023
                             for view in (crop, focal))  # fmt: skip
        whole_ms = median_ms(lambda: resize_whole(focal, image), args.repeats)  # noqa: B023
        print(f"| {name} | {crop_ms:.1f} | {focal_ms:.1f} | {whole_ms:.1f} | {focal_ms / crop_ms:.2f}x | "
              f"{whole_ms / focal_ms:.1f}x |")  # fmt: skip


if __name__ == "__main__":
    main()
