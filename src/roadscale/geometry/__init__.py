"""Camera geometry in numpy: intrinsics, back-projection, the flat-road prior, pitch and roll."""

from .backproject import backproject, pixel_rays, project, valid_depth_mask
from .intrinsics import (
    MONODEPTH2_KITTI_K_NORMALIZED,
    as_intrinsics,
    intrinsics_from_normalized,
    intrinsics_to_normalized,
    rescale_intrinsics,
)
from .orientation import normal_from_pitch_roll, pitch_roll_from_normal, tilt_from_vertical
from .road_prior import (
    RoadWindow,
    flat_road_depth,
    flat_road_window,
    flat_road_xz,
    level_road_scale,
    road_axes,
)

__all__ = [
    "MONODEPTH2_KITTI_K_NORMALIZED",
    "RoadWindow",
    "as_intrinsics",
    "backproject",
    "flat_road_depth",
    "flat_road_window",
    "flat_road_xz",
    "intrinsics_from_normalized",
    "level_road_scale",
    "road_axes",
    "intrinsics_to_normalized",
    "normal_from_pitch_roll",
    "pitch_roll_from_normal",
    "pixel_rays",
    "project",
    "rescale_intrinsics",
    "tilt_from_vertical",
    "valid_depth_mask",
]
