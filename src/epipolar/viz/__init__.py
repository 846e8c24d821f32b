"""Drawing functions that return images (BGR uint8 arrays) and open no window.

Two-view pictures (:mod:`epipolar.viz.twoview`): matches, epipolar lines, inlier coverage, residual
histogram, the depth evidence (:mod:`epipolar.viz.depth`: the inliers on and off the plane), and all
of them for a result (``result_figures``). Stereo pictures
(:mod:`epipolar.viz.stereo`): rectified pair with guide lines, colour-mapped disparity.
"""

from epipolar.viz.depth import draw_depth_evidence
from epipolar.viz.stereo import draw_disparity, draw_rectified_pair
from epipolar.viz.twoview import (
    display_model,
    draw_coverage,
    draw_epilines,
    draw_matches,
    draw_residual_histogram,
    result_figures,
)

__all__ = [
    "display_model",
    "draw_coverage",
    "draw_depth_evidence",
    "draw_disparity",
    "draw_epilines",
    "draw_matches",
    "draw_rectified_pair",
    "draw_residual_histogram",
    "result_figures",
]
