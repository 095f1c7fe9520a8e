"""The depth network shipped inside the package, trained here with ``roadscale train`` on the synthetic world.

It is small (RT-MonoDepth-S, float16, about 2.5 MB) and was trained from
scratch on synthetic drives only, so it is meant for the demo and for tests:
on real KITTI it is a domain-shifted model. ``model.json`` beside the weights
records how it was made (command, config, seed, training time, validation).
"""

from __future__ import annotations

import json
from importlib import resources
from pathlib import Path

# torch imported where used: the command line starts, and the numpy core runs, without loading it.

__all__ = ["SHIPPED_MODEL", "shipped_model_folder", "shipped_model_card", "load_shipped_depth_model"]

SHIPPED_MODEL = "synth_rtmonodepth_s_64x192"


def shipped_model_folder() -> Path:
    """The folder holding the shipped model's ``encoder.pth`` and ``depth.pth`` (Monodepth2 layout)."""
    folder = Path(str(resources.files(__name__) / SHIPPED_MODEL))
    if not (folder / "encoder.pth").is_file():
        raise FileNotFoundError(
            f"{folder}: the shipped depth model is missing; reinstall roadscale (pip install -e .)"
        )
    return folder


def shipped_model_card() -> dict:
    """How the shipped model was made (the contents of its ``model.json``)."""
    return json.loads((shipped_model_folder() / "model.json").read_text())


def load_shipped_depth_model(device: str = "cpu"):
    """The shipped ``DepthModel`` (float32 in memory)."""
    from ..networks import load_depth_model

    return load_depth_model(shipped_model_folder(), device=device)
