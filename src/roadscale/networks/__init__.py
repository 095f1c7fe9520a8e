"""Networks in PyTorch: Monodepth2 and RT-MonoDepth-S depth/pose networks, road segmentation.

- ``registry``: the one list of architectures, building them, recognising their weights;
- ``models``: ``DepthModel`` and ``PoseModel`` (torch modules) and image -> tensor;
- ``checkpoint``: reading and writing the official checkpoint files, strictly and safely;
- ``monodepth2``, ``rtmonodepth``, ``resnet``: one network per file, torchvision's parameter names.
"""

from .checkpoint import CheckpointError, load_depth_model, load_pose_model, save_depth_model, save_pose_model
from .layers import disp_to_depth
from .models import DepthModel, PoseModel, new_pose_model
from .monodepth2 import DepthDecoder, PoseDecoder, ResnetEncoder
from .registry import ARCHITECTURES, build_depth_networks, build_pose_networks, detect_architecture
from .rtmonodepth import RTMonoDepthSDecoder, RTMonoDepthSEncoder

__all__ = [
    "ARCHITECTURES",
    "CheckpointError",
    "DepthDecoder",
    "DepthModel",
    "PoseDecoder",
    "PoseModel",
    "RTMonoDepthSDecoder",
    "RTMonoDepthSEncoder",
    "ResnetEncoder",
    "build_depth_networks",
    "build_pose_networks",
    "detect_architecture",
    "disp_to_depth",
    "load_depth_model",
    "load_pose_model",
    "new_pose_model",
    "save_depth_model",
    "save_pose_model",
]
