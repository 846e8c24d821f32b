"""Stereo: rig calibration, rectification (calibrated and from F), dense disparity and 3D."""

from epipolar.stereo.disparity import DisparityOptions, DisparityResult, compute_disparity, fill_holes
from epipolar.stereo.sparse import RectifiedMatches, match_pair

__all__ = [
    "DisparityOptions",
    "DisparityResult",
    "RectifiedMatches",
    "compute_disparity",
    "fill_holes",
    "match_pair",
]
