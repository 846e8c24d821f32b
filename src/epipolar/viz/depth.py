"""The depth evidence of a two-view result: which inliers a plane explains and which fix the epipole.

``F = [e']x H`` for a plane H: the inliers on the plane fit every epipole, so F's epipole rests on the
inliers off the plane alone, each of them on the line through e' and the point where H puts it (the
plane-plus-parallax of Irani & Anandan 1998). The picture shows image 2 with both kinds and those
lines, the place where they meet and the region the off-plane inliers cover: what the ``homography``
and ``depth_coverage`` checks count.
"""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np

from epipolar.config import DiagnosisOptions
from epipolar.diagnose.metrics import distinct_mask, plane_test_rows
from epipolar.geometry import epipoles
from epipolar.results import TwoViewResult
from epipolar.validation import check_matrix, check_point_pair
from epipolar.viz._common import INLIER, as_bgr, check_mask, fit_width, put_text, scale_points, to_px

#: Off-plane inliers and their parallax (BGR orange), the epipole (white).
OFF_PLANE = (0, 140, 255)
EPIPOLE = (255, 255, 255)


def draw_depth_evidence(
    image2: np.ndarray,
    pts1: np.ndarray,
    pts2: np.ndarray,
    H: np.ndarray,
    on_plane: np.ndarray,
    off_plane: np.ndarray,
    F: np.ndarray | None = None,
    *,
    max_width: int | None = 1000,
) -> np.ndarray:
    """Image 2 with the inliers on the plane (green) and off it (orange, each joined to ``H x1``).

    Args:
        image2: (H, W) or (H, W, 3) uint8, the second image.
        pts1, pts2: (N, 2) float64 pixels of the matches in image 1 / image 2.
        H: (3, 3) homography from image 1 to image 2 (pixels of the images as given).
        on_plane, off_plane: (N,) bool: the inliers H explains, and those clearly off it.
        F: (3, 3) fundamental matrix (``x2^T F x1 = 0``); its epipole in image 2 is marked when it
            falls inside the picture.
        max_width: width of the picture in px; None keeps full size.

    Returns:
        (H', W', 3) uint8 BGR: the image dimmed, the convex hull of the off-plane inliers outlined,
        a legend with the counts and the hull's share of the image.
    """
    img = as_bgr(image2, "image2")
    pts1, pts2 = check_point_pair(pts1, pts2)
    H = check_matrix(H, "H")
    plane = check_mask(on_plane, len(pts1), "on_plane")
    off = check_mask(off_plane, len(pts1), "off_plane")
    height, width = img.shape[:2]
    small, scale = fit_width(img, max_width)
    out = (small.astype(np.float32) * 0.5).astype(np.uint8)
    mapped = np.c_[pts1, np.ones(len(pts1))] @ H.T
    with np.errstate(divide="ignore", invalid="ignore"):
        predicted = mapped[:, :2] / mapped[:, 2:]
    a, b = scale_points(predicted, scale), scale_points(pts2, scale)
    for p in b[plane & ~off]:
        cv2.circle(out, to_px(p), 2, INLIER, -1, cv2.LINE_AA)
    shown = off & np.all(np.isfinite(a), axis=1)
    for p, q in zip(a[shown], b[shown], strict=True):
        cv2.line(out, to_px(p), to_px(q), OFF_PLANE, 1, cv2.LINE_AA)
    for q in b[off]:
        cv2.circle(out, to_px(q), 3, OFF_PLANE, -1, cv2.LINE_AA)
    share = None
    if np.count_nonzero(off) >= 3:
        hull = cv2.convexHull(pts2[off].astype(np.float32))
        share = float(cv2.contourArea(hull)) / float(width * height)
        outline = scale_points(hull.reshape(-1, 2).astype(np.float64), scale)
        cv2.polylines(out, [np.round(outline).astype(np.int32)], True, OFF_PLANE, 1, cv2.LINE_AA)
    if F is not None:
        _mark_epipole(out, F, scale)
    text = f"{np.count_nonzero(plane & ~off)} inliers on the plane, {np.count_nonzero(off)} clearly off it"
    if share is not None:
        text += f" (hull {share:.1%} of image 2)"
    cv2.rectangle(out, (0, 0), (out.shape[1] - 1, 22), (0, 0, 0), -1)
    put_text(out, text, (6, 16), 0.45, (255, 255, 255))
    return out


def _mark_epipole(out: np.ndarray, F: np.ndarray, scale: tuple[float, float]) -> None:
    """A cross at F's epipole in image 2 (``F^T e' = 0``) when it falls inside the picture."""
    epipole = epipoles(F)[1]
    if abs(epipole[2]) < 1e-12:
        return
    p = scale_points((epipole[:2] / epipole[2])[None], scale)[0]
    h, w = out.shape[:2]
    if 0 <= p[0] < w and 0 <= p[1] < h:
        cv2.drawMarker(out, to_px(p), EPIPOLE, cv2.MARKER_CROSS, 18, 2, cv2.LINE_AA)


def depth_figure(result: TwoViewResult, image2: Any, F: np.ndarray | None) -> np.ndarray | None:
    """``draw_depth_evidence`` for an ``analyze`` result, on the rows its planar test counted
    (``diagnose.metrics.plane_test_rows``); None without a homography or a competing F / E."""
    m, H = result.matches, result.models.get("H")
    opts = DiagnosisOptions(**result.inputs["options"]["diagnosis"])
    rows = plane_test_rows(m, result.models, distinct_mask(m), opts)
    if rows is None or rows[1] is None or H is None or H.matrix is None:
        return None
    counted, off, _, on_plane = rows
    return draw_depth_evidence(image2, m.pts1, m.pts2, np.asarray(H.matrix), on_plane & counted, off, F)
