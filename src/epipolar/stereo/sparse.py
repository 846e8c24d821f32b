"""Sparse matches on a (supposedly) rectified pair: the disparity range and the |dy| check share them.

On a rectified pair every correct match has ``y_right == y_left`` and ``x_right = x_left - d`` with
``d >= 0`` the disparity (docs/conventions.md). Matches come from ORB on images downscaled so the
longer side is at most ``max_side``, with a single pyramid level (the two views of a rectified pair
have the same scale; one level is 2-3x faster than ORB's default 8 and the range only needs a few
hundred matches: 512 px and 600 features give the same range as 640 / 1000 on both Middlebury pairs
at half the cost) and the mutual check; coordinates are mapped back to input pixels.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from epipolar.errors import BackendError
from epipolar.features import detect, match
from epipolar.io.images import to_gray


@dataclass(frozen=True)
class RectifiedMatches:
    """Matches between a left and a right image.

    Attributes:
        pts_left, pts_right: (N, 2) float64 pixel (x, y) in the left / right input image.
    """

    pts_left: np.ndarray
    pts_right: np.ndarray

    def __len__(self) -> int:
        return int(self.pts_left.shape[0])

    @property
    def dy(self) -> np.ndarray:
        """(N,) vertical offsets ``y_right - y_left`` in px (0 on a perfectly rectified pair)."""
        return self.pts_right[:, 1] - self.pts_left[:, 1]

    @property
    def disparity(self) -> np.ndarray:
        """(N,) disparities ``x_left - x_right`` in px."""
        return self.pts_left[:, 0] - self.pts_right[:, 0]

    def dy_stats(self) -> dict:
        """Median and 90th percentile of |dy| in px (None without matches) and the match count."""
        if len(self) == 0:
            return {"matches": 0, "median_abs_dy_px": None, "p90_abs_dy_px": None}
        ady = np.abs(self.dy)
        return {
            "matches": len(self),
            "median_abs_dy_px": float(np.median(ady)),
            "p90_abs_dy_px": float(np.percentile(ady, 90)),
        }


def match_pair(
    left: np.ndarray,
    right: np.ndarray,
    max_side: int = 512,
    max_features: int = 600,
    detector: str = "orb",
) -> RectifiedMatches:
    """Match ``left`` and ``right`` ((H, W) or (H, W, 3) uint8) with the mutual check.

    ``detector="orb"``: single-level ORB (fast; integer keypoint positions at full resolution, fine
    for a disparity range). ``"sift"``: SIFT with the ratio test (sub-pixel positions, far fewer wrong
    matches on repetitive texture such as a chessboard): what the |dy| check wants.
    """
    gray_left, gray_right = to_gray(left), to_gray(right)
    scale = min(1.0, max_side / max(gray_left.shape))
    if scale < 1.0:
        gray_left = cv2.resize(gray_left, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
        gray_right = cv2.resize(gray_right, None, fx=scale, fy=scale, interpolation=cv2.INTER_AREA)
    if detector == "sift":
        found = match(
            detect(gray_left, "sift", max_features, scale),
            detect(gray_right, "sift", max_features, scale),
            ratio=0.8,
            cross_check=True,
        )
        return RectifiedMatches(found.pts1, found.pts2)
    orb = cv2.ORB_create(max_features, nlevels=1)
    try:
        keypoints_left, descriptors_left = orb.detectAndCompute(gray_left, None)
        keypoints_right, descriptors_right = orb.detectAndCompute(gray_right, None)
        if descriptors_left is None or descriptors_right is None:
            return RectifiedMatches(np.zeros((0, 2)), np.zeros((0, 2)))
        found = cv2.BFMatcher(cv2.NORM_HAMMING, crossCheck=True).match(descriptors_left, descriptors_right)
    except cv2.error as exc:
        raise BackendError(f"ORB matching failed in OpenCV: {exc.err}") from None
    if not found:
        return RectifiedMatches(np.zeros((0, 2)), np.zeros((0, 2)))
    pts_left = np.array([keypoints_left[m.queryIdx].pt for m in found], dtype=np.float64)
    pts_right = np.array([keypoints_right[m.trainIdx].pt for m in found], dtype=np.float64)
    # Pixel-centre convention when mapping back: x = (x' + 0.5) / s - 0.5.
    return RectifiedMatches((pts_left + 0.5) / scale - 0.5, (pts_right + 0.5) / scale - 0.5)
