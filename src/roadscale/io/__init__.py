"""File input and output: atomic writes, depth and mask files."""

from .atomic import atomic_open, save_npy, write_bytes, write_json, write_text
from .images import (
    InputError,
    colorize,
    depth_from_disparity,
    read_depth_file,
    read_mask_png,
    read_rgb,
    write_depth_png16,
    write_png,
)

__all__ = [
    "InputError",
    "colorize",
    "atomic_open",
    "depth_from_disparity",
    "read_depth_file",
    "read_mask_png",
    "read_rgb",
    "save_npy",
    "write_bytes",
    "write_depth_png16",
    "write_json",
    "write_png",
    "write_text",
]
