"""COLMAP's pixel convention, the one place it is converted.

COLMAP puts the centre of the top-left pixel at (0.5, 0.5); OpenCV and epipolar at (0, 0)
(docs/conventions.md). Keypoints of a COLMAP database and principal points of its ``cameras.txt``
go through these two functions and nowhere else.
"""

from __future__ import annotations

import numpy as np


def to_colmap_pixels(pts: np.ndarray) -> np.ndarray:
    """OpenCV pixels (centre of the top-left pixel at 0, 0) to COLMAP's (at 0.5, 0.5): (N, 2) + 0.5."""
    return np.asarray(pts, dtype=np.float64) + 0.5


def from_colmap_pixels(pts: np.ndarray) -> np.ndarray:
    """COLMAP pixels to OpenCV's: (N, 2) - 0.5 (the inverse of ``to_colmap_pixels``)."""
    return np.asarray(pts, dtype=np.float64) - 0.5
