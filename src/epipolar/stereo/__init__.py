"""Stereo: rig calibration, rectification (calibrated and from F), dense disparity and 3D.

Conventions in docs/conventions.md ("Stereo"): disparity of the left image, ``x_right = x_left - d``,
float32 px with NaN where invalid; a rig's ``R, T`` are cam2_from_cam1.
"""

from epipolar.stereo.calibrate import Board, calibrate_camera, calibrate_stereo, detect_board, detect_views
from epipolar.stereo.disparity import DisparityOptions, DisparityResult, compute_disparity, fill_holes
from epipolar.stereo.pipeline import (
    DepthResult,
    RectificationResult,
    depth_from_rectified,
    depth_from_rig,
    geometry_of_middlebury,
    geometry_of_pair,
    rectify_from_fundamental,
    rectify_with_rig,
)
from epipolar.stereo.reconstruct import (
    RectifiedGeometry,
    depth_from_disparity,
    depth_to_png16,
    points_from_disparity,
)
from epipolar.stereo.rectify import (
    RectificationCheck,
    RectificationError,
    Rectifier,
    check_rectified,
    rectifier_for,
    rectify_uncalibrated,
)
from epipolar.stereo.rig import StereoRig, load_rig, save_rig
from epipolar.stereo.sparse import RectifiedMatches, match_pair

__all__ = [
    "Board",
    "DepthResult",
    "RectificationResult",
    "DisparityOptions",
    "DisparityResult",
    "RectificationCheck",
    "RectificationError",
    "RectifiedGeometry",
    "RectifiedMatches",
    "Rectifier",
    "StereoRig",
    "calibrate_camera",
    "calibrate_stereo",
    "check_rectified",
    "compute_disparity",
    "depth_from_disparity",
    "depth_from_rectified",
    "depth_from_rig",
    "depth_to_png16",
    "detect_board",
    "detect_views",
    "fill_holes",
    "geometry_of_middlebury",
    "geometry_of_pair",
    "load_rig",
    "match_pair",
    "points_from_disparity",
    "rectifier_for",
    "rectify_from_fundamental",
    "rectify_with_rig",
    "rectify_uncalibrated",
    "save_rig",
]
