"""KITTI: calibration files, Velodyne ground truth, split files and the raw/object layouts."""

from .calib import (
    CAMERA_OF_SIDE,
    CameraCalibration,
    load_object_calibration,
    load_raw_calibration,
    read_calib_file,
)
from .dataset import GT_KINDS, KittiFrames
from .lidar_road import LidarGround, lidar_ground, velodyne_to_camera
from .split import KittiObjectLayout, KittiRawLayout, SplitEntry, read_split_file, write_split_file
from .velodyne import (
    depth_map_from_velodyne,
    generate_depth_map,
    generate_depth_map_object,
    load_velodyne_points,
    project_velodyne,
)

__all__ = [
    "CAMERA_OF_SIDE",
    "GT_KINDS",
    "CameraCalibration",
    "KittiFrames",
    "KittiObjectLayout",
    "KittiRawLayout",
    "LidarGround",
    "SplitEntry",
    "depth_map_from_velodyne",
    "generate_depth_map",
    "generate_depth_map_object",
    "lidar_ground",
    "load_object_calibration",
    "load_raw_calibration",
    "load_velodyne_points",
    "project_velodyne",
    "read_calib_file",
    "read_split_file",
    "velodyne_to_camera",
    "write_split_file",
]
