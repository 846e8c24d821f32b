"""OpenCV's robust estimators (RANSAC, LMedS and the USAC family).

OpenCV 5.1 can return None, stack several solutions (3k x 3) or raise from inside a solver
(``solvePoly`` assertions on real ScanNet matches with RANSAC): every call is wrapped so that these
become candidates or a failure message, never an exception.
"""

from __future__ import annotations

import cv2
import numpy as np

from epipolar.estimation.backends.base import RansacSettings, RawFit
from epipolar.geometry.homogeneous import from_homogeneous, to_homogeneous

_METHODS = {
    "opencv-usac-accurate": cv2.USAC_ACCURATE,
    "opencv-usac-magsac": cv2.USAC_MAGSAC,
    "opencv-ransac": cv2.RANSAC,
    "opencv-lmeds": cv2.LMEDS,
}


def split_stacked(matrix: np.ndarray | None) -> list[np.ndarray]:
    """Split OpenCV's (3k, 3) stacked solutions into finite (3, 3) candidates."""
    if matrix is None:
        return []
    matrix = np.asarray(matrix, dtype=np.float64)
    if matrix.ndim != 2 or matrix.shape[1] != 3 or matrix.shape[0] % 3 != 0:
        return []
    blocks = [matrix[i : i + 3] for i in range(0, matrix.shape[0], 3)]
    return [b.copy() for b in blocks if np.all(np.isfinite(b)) and np.linalg.norm(b) > 0]


def _message(exc: cv2.error) -> str:
    text = (getattr(exc, "err", None) or str(exc)).strip().splitlines()
    return text[-1] if text else "unknown OpenCV error"


class OpenCVBackend:
    """``cv2.findFundamentalMat`` / ``findEssentialMat`` / ``findHomography`` with one method flag."""

    def __init__(self, name: str) -> None:
        if name not in _METHODS:
            raise KeyError(name)
        self.name = name
        self._method = _METHODS[name]

    def fundamental(self, pts1, pts2, threshold_px, settings: RansacSettings) -> RawFit:
        # RANSAC-type F needs 8 points in OpenCV; with exactly 7 the 7-point solver is the only option.
        method = cv2.FM_7POINT if len(pts1) == 7 else self._method
        cv2.setRNGSeed(settings.seed)
        try:
            F, _ = cv2.findFundamentalMat(
                pts1, pts2, method, threshold_px, settings.confidence, settings.max_iterations
            )
        except cv2.error as exc:
            return RawFit(message=f"OpenCV findFundamentalMat failed: {_message(exc)}")
        candidates = split_stacked(F)
        return RawFit(candidates, message="" if candidates else "OpenCV findFundamentalMat returned no model")

    def essential(self, pts1, pts2, K1, K2, threshold_px, settings: RansacSettings) -> RawFit:
        # Normalize with each camera's own K so different cameras work; the pixel threshold is
        # converted with the mean focal length of both (what OpenCV does internally for one K).
        x1 = _normalize(pts1, K1)
        x2 = _normalize(pts2, K2)
        focal = (K1[0, 0] + K1[1, 1] + K2[0, 0] + K2[1, 1]) / 4.0
        cv2.setRNGSeed(settings.seed)
        try:
            E, _ = cv2.findEssentialMat(
                x1,
                x2,
                np.eye(3),
                self._method,
                settings.confidence,
                threshold_px / focal,
                settings.max_iterations,
            )
        except cv2.error as exc:
            return RawFit(message=f"OpenCV findEssentialMat failed: {_message(exc)}")
        candidates = split_stacked(E)
        return RawFit(candidates, message="" if candidates else "OpenCV findEssentialMat returned no model")

    def homography(self, pts1, pts2, threshold_px, settings: RansacSettings) -> RawFit:
        cv2.setRNGSeed(settings.seed)
        try:
            H, _ = cv2.findHomography(
                pts1,
                pts2,
                self._method,
                threshold_px,
                maxIters=settings.max_iterations,
                confidence=settings.confidence,
            )
        except cv2.error as exc:
            return RawFit(message=f"OpenCV findHomography failed: {_message(exc)}")
        candidates = split_stacked(H)
        return RawFit(candidates, message="" if candidates else "OpenCV findHomography returned no model")


def _normalize(pts: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Pixel -> normalized coordinates with a pinhole K (points are already undistorted)."""
    return np.ascontiguousarray(from_homogeneous(to_homogeneous(pts) @ np.linalg.inv(K).T))
