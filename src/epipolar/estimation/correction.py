"""Optimal correction of correspondences to satisfy the epipolar constraint exactly.

Hartley & Sturm (1997), "Triangulation" (H&Z 12.5): the pair ``(x1', x2')`` nearest to ``(x1, x2)`` in
image distance with ``x2'^T F x1' = 0``, found by a sixth-degree polynomial per match
(``cv2.correctMatches``). Triangulating the corrected pair is the maximum-likelihood triangulation
under Gaussian pixel noise; the plain linear triangulation of the noisy pair is not.
"""

from __future__ import annotations

import cv2
import numpy as np

from epipolar.errors import BackendError, InputError
from epipolar.geometry import enforce_rank2
from epipolar.validation import check_matrix, check_point_pair


def correct_matches(F: np.ndarray, pts1: np.ndarray, pts2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Move each correspondence the least (in pixels) so that ``x2^T F x1 = 0`` holds exactly.

    Args:
        F: (3, 3) fundamental matrix, ``x2^T F x1 = 0`` (docs/conventions.md); made rank 2 first.
        pts1, pts2: (N, 2) float64 pixel (x, y) in image 1 / image 2 (N may be 0).

    Returns:
        ``(pts1, pts2)``, (N, 2) float64 pixels on corresponding epipolar lines of F.

    Raises:
        InputError: wrong shapes, non-finite values, or an F that is zero.
    """
    F = check_matrix(F, "F")
    a, b = check_point_pair(pts1, pts2)
    if not np.any(F):
        raise InputError("F: expected a fundamental matrix, got all zeros")
    if a.shape[0] == 0:
        return a, b
    F = enforce_rank2(F / np.linalg.norm(F))
    # Centre and scale the pixels first (Hartley normalization): the polynomial's coefficients then
    # have comparable magnitudes, and the correction is invariant to the similarity.
    T1, T2 = _similarity(a, b), _similarity(b, a)
    Fn = np.linalg.inv(T2).T @ F @ np.linalg.inv(T1)
    try:
        c1, c2 = cv2.correctMatches(Fn, _apply(T1, a)[None], _apply(T2, b)[None])
    except cv2.error as exc:
        raise BackendError(f"cv2.correctMatches failed on {a.shape[0]} matches: {exc.err}") from None
    out1, out2 = _apply(np.linalg.inv(T1), c1[0]), _apply(np.linalg.inv(T2), c2[0])
    # A match whose correction failed numerically keeps its input (never NaN coordinates).
    bad = ~(np.isfinite(out1).all(axis=1) & np.isfinite(out2).all(axis=1))
    out1[bad], out2[bad] = a[bad], b[bad]
    return out1, out2


def _similarity(pts: np.ndarray, other: np.ndarray) -> np.ndarray:
    """One scale for both images (so distances keep their ratio), each image centred on its points."""
    spread = np.sqrt(np.mean(np.sum((np.vstack([pts, other]) - np.vstack([pts, other]).mean(0)) ** 2, 1)))
    s = 1.0 / spread if spread > 0 else 1.0
    c = pts.mean(axis=0)
    return np.array([[s, 0, -s * c[0]], [0, s, -s * c[1]], [0, 0, 1.0]])


def _apply(T: np.ndarray, pts: np.ndarray) -> np.ndarray:
    return np.asarray(pts, dtype=np.float64) @ T[:2, :2].T + T[:2, 2]
