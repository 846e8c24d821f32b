"""Input and output: images (safe decoding with size limits) and camera calibration files."""

from epipolar.io.calibration import load_camera, save_camera, save_camera_json
from epipolar.io.images import DEFAULT_MAX_PIXELS, image_size, load_image, read_image_size, to_gray

__all__ = [
    "DEFAULT_MAX_PIXELS",
    "image_size",
    "load_camera",
    "load_image",
    "read_image_size",
    "save_camera",
    "save_camera_json",
    "to_gray",
]
