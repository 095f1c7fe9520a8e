"""Networks in PyTorch: Monodepth2 and RT-MonoDepth-S depth/pose networks, road segmentation."""

from .checkpoint import (
    ARCHITECTURES,
    CheckpointError,
    DepthModel,
    PoseModel,
    build_depth_networks,
    detect_architecture,
    load_depth_model,
    load_pose_model,
    new_pose_model,
    save_depth_model,
    save_pose_model,
)
from .layers import disp_to_depth
from .monodepth2 import DepthDecoder, PoseDecoder, ResnetEncoder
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
    "detect_architecture",
    "disp_to_depth",
    "load_depth_model",
    "load_pose_model",
    "new_pose_model",
    "save_depth_model",
    "save_pose_model",
]
