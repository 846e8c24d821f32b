"""Pictures of a two-view result: matches, epipolar lines, inlier coverage, residual histogram.

Every function returns a new BGR uint8 image and opens no window. Points are (N, 2) float64 pixels of
the images as given (docs/conventions.md); ``max_width`` downscales the picture, never the geometry:
points and lines are mapped onto the resized image.
"""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np

from epipolar.errors import InputError
from epipolar.geometry import epilines_in_image1, epilines_in_image2, fundamental_from_essential
from epipolar.results import ModelFit, TwoViewResult
from epipolar.validation import check_matrix, check_point_pair, check_points, check_positive
from epipolar.viz._common import (
    BACKGROUND,
    GRID,
    INLIER,
    OUTLIER,
    TEXT,
    THRESHOLD,
    as_bgr,
    check_int,
    check_mask,
    clip_line,
    fit_width,
    fmt,
    put_text,
    scale_points,
    side_by_side,
    to_px,
)
from epipolar.viz.depth import depth_figure

_SHIFT = 4  # sub-pixel drawing: OpenCV takes coordinates times 2**shift
_ONE = 1 << _SHIFT


def _sub(point: np.ndarray) -> tuple[int, int]:
    return int(round(float(point[0]) * _ONE)), int(round(float(point[1]) * _ONE))


def _pair_canvas(image1, image2, max_width):
    img1, img2 = as_bgr(image1, "image1"), as_bgr(image2, "image2")
    half = None if max_width is None else max(1, check_int(max_width, "max_width", 2) // 2)
    small1, s1 = fit_width(img1, half)
    small2, s2 = fit_width(img2, half)
    return side_by_side(small1, small2), small1.shape[1], (img1.shape[:2], img2.shape[:2]), s1, s2


def palette(n: int) -> list[tuple[int, int, int]]:
    """``n`` well separated, saturated BGR colours (hues evenly spaced)."""
    hsv = np.zeros((1, max(n, 1), 3), dtype=np.uint8)
    hsv[0, :, 0] = (np.arange(max(n, 1)) * 180 / max(n, 1)).astype(np.uint8)
    hsv[0, :, 1] = 230
    hsv[0, :, 2] = 235
    return [tuple(int(v) for v in c) for c in cv2.cvtColor(hsv, cv2.COLOR_HSV2BGR)[0][:n]]


def draw_matches(
    image1: np.ndarray,
    image2: np.ndarray,
    pts1: np.ndarray,
    pts2: np.ndarray,
    inliers: np.ndarray | None = None,
    *,
    max_lines: int = 300,
    max_width: int | None = 1600,
    seed: int = 0,
) -> np.ndarray:
    """Matches side by side: inliers green, outliers red.

    Args:
        image1, image2: (H, W) or (H, W, 3) BGR uint8 images.
        pts1, pts2: (N, 2) float64 pixel (x, y) of the matches in each image.
        inliers: (N,) bool; None means all are inliers.
        max_lines: every match gets its two end points; at most this many (a seeded sample, outliers
            and inliers in proportion) also get the line joining them, so the picture stays readable.
        max_width: width of the whole picture in px (each image gets half); None keeps full size.

    Returns:
        (H', W1' + W2', 3) uint8 BGR; image 2 starts at column W1'.
    """
    pts1, pts2 = check_point_pair(pts1, pts2)
    mask = check_mask(inliers, len(pts1))
    max_lines = check_int(max_lines, "max_lines", 0)
    canvas, offset, _, s1, s2 = _pair_canvas(image1, image2, max_width)
    a = scale_points(pts1, s1)
    b = scale_points(pts2, s2) + [offset, 0]
    rng = np.random.default_rng(seed)
    with_line = np.zeros(len(a), dtype=bool)
    if len(a):
        with_line[rng.permutation(len(a))[:max_lines]] = True
    # Outliers first so the inliers stay visible on top.
    for group, color in ((~mask, OUTLIER), (mask, INLIER)):
        for i in np.flatnonzero(group):
            if with_line[i]:
                cv2.line(canvas, _sub(a[i]), _sub(b[i]), color, 1, cv2.LINE_AA, _SHIFT)
        for i in np.flatnonzero(group):
            cv2.circle(canvas, to_px(a[i]), 2, color, -1, cv2.LINE_AA)
            cv2.circle(canvas, to_px(b[i]), 2, color, -1, cv2.LINE_AA)
    return canvas


def draw_epilines(
    image1: np.ndarray,
    image2: np.ndarray,
    F: np.ndarray,
    pts1: np.ndarray,
    pts2: np.ndarray,
    inliers: np.ndarray | None = None,
    *,
    num: int = 16,
    max_width: int | None = 1600,
    seed: int = 0,
) -> np.ndarray:
    """Epipolar lines of a sample of inliers in both images, each with its point, one colour per match.

    In image 2 the line of match i is ``F x1_i`` and should pass through ``x2_i``; in image 1 it is
    ``F^T x2_i`` through ``x1_i``. A point off its line is the residual you are looking at.

    Args:
        F: (3, 3) with ``x2^T F x1 = 0`` in pixels of the images as given.
        pts1, pts2, inliers: as in :func:`draw_matches`; lines are drawn for inliers only.
        num: how many inliers (seeded sample).
    """
    F = check_matrix(F, "F")
    pts1, pts2 = check_point_pair(pts1, pts2)
    mask = check_mask(inliers, len(pts1))
    num = check_int(num, "num", 1)
    canvas, offset, (shape1, shape2), s1, s2 = _pair_canvas(image1, image2, max_width)
    chosen = np.flatnonzero(mask)
    if len(chosen) > num:
        chosen = np.sort(np.random.default_rng(seed).choice(chosen, num, replace=False))
    lines2 = epilines_in_image2(F, pts1[chosen])
    lines1 = epilines_in_image1(F, pts2[chosen])
    for color, i, l1, l2 in zip(palette(len(chosen)), chosen, lines1, lines2, strict=True):
        for line, shape, scale, shift, point in (
            (l1, shape1, s1, 0, pts1[i]),
            (l2, shape2, s2, offset, pts2[i]),
        ):
            ends = clip_line(line, shape[1], shape[0])
            if ends is not None:
                p, q = (scale_points(e[None], scale)[0] + [shift, 0] for e in ends)
                cv2.line(canvas, _sub(p), _sub(q), color, 1, cv2.LINE_AA, _SHIFT)
            centre = scale_points(point[None], scale)[0] + [shift, 0]
            cv2.circle(canvas, to_px(centre), 4, color, -1, cv2.LINE_AA)
            cv2.circle(canvas, to_px(centre), 4, (0, 0, 0), 1, cv2.LINE_AA)
    return canvas


def coverage_counts(pts: np.ndarray, width: int, height: int, grid: tuple[int, int]) -> np.ndarray:
    """(rows, cols) int count of points per cell of a ``grid = (cols, rows)`` over a W x H image."""
    cols, rows = grid
    counts = np.zeros((rows, cols), dtype=np.int64)
    if len(pts):
        cx = np.clip(((pts[:, 0] + 0.5) * cols / width).astype(int), 0, cols - 1)
        cy = np.clip(((pts[:, 1] + 0.5) * rows / height).astype(int), 0, rows - 1)
        np.add.at(counts, (cy, cx), 1)
    return counts


def draw_coverage(
    image: np.ndarray,
    pts: np.ndarray,
    inliers: np.ndarray | None = None,
    *,
    grid: tuple[int, int] = (8, 6),
    max_width: int | None = 1000,
) -> np.ndarray:
    """How the inliers spread over the image: a grid of cells, green by inlier count, red when empty.

    Geometry from inliers bunched in one corner extrapolates badly elsewhere; empty cells show where.

    Args:
        image: (H, W) or (H, W, 3) uint8, the image the points belong to.
        pts: (N, 2) float64 pixels; inliers: (N,) bool (None: all).
        grid: (columns, rows).

    Returns:
        (H', W', 3) uint8 BGR, the image dimmed with tinted cells, the count in each cell and the points.
    """
    img = as_bgr(image, "image")
    pts = check_points(pts, "pts")
    mask = check_mask(inliers, len(pts))
    if not (isinstance(grid, (tuple, list)) and len(grid) == 2):
        raise InputError(f"grid: expected (columns, rows), got {grid!r}")
    cols, rows = check_int(grid[0], "grid columns"), check_int(grid[1], "grid rows")
    height, width = img.shape[:2]
    counts = coverage_counts(pts[mask], width, height, (cols, rows))
    small, scale = fit_width(img, max_width)
    out = (small.astype(np.float32) * 0.55).astype(np.uint8)
    h, w = out.shape[:2]
    top = max(counts.max(), 1)
    tint = np.zeros_like(out)
    for r in range(rows):
        for c in range(cols):
            y0, y1 = round(r * h / rows), round((r + 1) * h / rows)
            x0, x1 = round(c * w / cols), round((c + 1) * w / cols)
            n = counts[r, c]
            tint[y0:y1, x0:x1] = (
                OUTLIER if n == 0 else tuple(int(v * (0.35 + 0.65 * n / top)) for v in INLIER)
            )
    out = cv2.addWeighted(out, 0.6, tint, 0.4, 0)
    for r in range(rows + 1):
        y = min(round(r * h / rows), h - 1)
        cv2.line(out, (0, y), (w - 1, y), GRID, 1)
    for c in range(cols + 1):
        x = min(round(c * w / cols), w - 1)
        cv2.line(out, (x, 0), (x, h - 1), GRID, 1)
    for p in scale_points(pts[mask], scale):
        cv2.circle(out, to_px(p), 1, (255, 255, 255), -1)
    for r in range(rows):
        for c in range(cols):
            x0, y0 = round(c * w / cols), round(r * h / rows)
            put_text(out, str(int(counts[r, c])), (x0 + 4, y0 + 16), 0.45, (255, 255, 255))
    return out


def draw_residual_histogram(
    residuals: np.ndarray,
    threshold_px: float,
    *,
    bins: int = 40,
    max_value: float | None = None,
    size: tuple[int, int] = (720, 300),
    title: str = "Sampson distance (px)",
) -> np.ndarray:
    """Histogram of residuals (px) with the inlier threshold drawn as a red vertical line.

    Bars at or under the threshold are green, over it grey. Non-finite residuals (no model) are counted
    in the caption, not drawn.

    Args:
        residuals: (N,) px, e.g. ``ModelFit.residuals``.
        threshold_px: the inlier threshold, px (> 0).
        bins: number of bars.
        max_value: right end of the axis; default 4 x the threshold, so the threshold falls on a bar
            edge and the shape of the inlier distribution shows. Larger residuals are piled into the
            last bar and counted in the caption.
        size: (width, height) of the picture in px.

    Returns:
        (height, width, 3) uint8 BGR.
    """
    values = np.asarray(residuals, dtype=np.float64) if not isinstance(residuals, (str, bytes)) else None
    if values is None or values.ndim != 1:
        raise InputError(f"residuals: expected a (N,) array, got {np.shape(residuals)}")
    threshold_px = check_positive(threshold_px, "threshold_px")
    bins = check_int(bins, "bins")
    if not (isinstance(size, (tuple, list)) and len(size) == 2):
        raise InputError(f"size: expected (width, height), got {size!r}")
    width, height = check_int(size[0], "size width", 200), check_int(size[1], "size height", 120)
    finite = values[np.isfinite(values)]
    if max_value is None:
        max_value = 4.0 * threshold_px
    max_value = check_positive(max_value, "max_value")
    counts, edges = np.histogram(np.clip(finite, 0.0, max_value), bins=bins, range=(0.0, max_value))

    out = np.full((height, width, 3), BACKGROUND, dtype=np.uint8)
    left, right, top_m, bottom = 50, width - 15, 28, height - 38
    cv2.rectangle(out, (left, top_m), (right, bottom), GRID, 1)
    peak = max(int(counts.max()) if len(counts) else 0, 1)

    def x_of(v: float) -> int:
        return int(round(left + (right - left) * v / max_value))

    for count, lo, hi in zip(counts, edges[:-1], edges[1:], strict=True):
        if count == 0:
            continue
        y = int(round(bottom - (bottom - top_m) * count / peak))
        color = INLIER if (lo + hi) / 2 <= threshold_px else (150, 150, 150)
        cv2.rectangle(out, (x_of(lo) + 1, y), (max(x_of(hi) - 1, x_of(lo) + 1), bottom - 1), color, -1)
    for k in range(6):
        v = max_value * k / 5
        put_text(out, fmt(v), (x_of(v) - 10, bottom + 16), 0.4)
        cv2.line(out, (x_of(v), bottom), (x_of(v), bottom + 4), TEXT, 1)
    put_text(out, str(peak), (4, top_m + 10), 0.4)
    put_text(out, "0", (30, bottom), 0.4)
    if threshold_px <= max_value:
        xt = x_of(threshold_px)
        cv2.line(out, (xt, top_m), (xt, bottom), THRESHOLD, 2)
        label = f"threshold {fmt(threshold_px)} px"
        put_text(out, label, (min(xt + 5, right - 150), top_m + 14), 0.42, THRESHOLD)
    not_finite = len(values) - len(finite)
    over = int(np.count_nonzero(finite > max_value))
    caption = f"{title}: {len(finite)} matches"
    caption += f", {over} over {fmt(max_value)} px (last bar)" if over else ""
    caption += f", {not_finite} without a residual" if not_finite else ""
    put_text(out, caption, (left, 18), 0.48)
    put_text(out, "px", (right - 14, height - 8), 0.4)
    return out


def display_model(result: TwoViewResult) -> tuple[np.ndarray | None, ModelFit | None]:
    """The F (pixels of the images as given) and the fit whose inliers the pictures show.

    The primary model of the diagnosis when it can be drawn in pixels: E (through
    ``F = K2^-T E K1^-1``) when the cameras have no lens distortion, since E's residuals are then
    Sampson distances under that very F; otherwise the F fit. (None, None) when no model was found.
    """
    primary = result.diagnosis.metrics.get("model")
    fit_e, fit_f = result.models.get("E"), result.models.get("F")
    cams = result.inputs.get("camera1"), result.inputs.get("camera2")
    pinhole = all(c is not None and c.get("model", "pinhole") == "pinhole" for c in cams)
    undistorted = pinhole and not any(any(c.get("dist") or []) for c in cams)
    if primary == "E" and fit_e is not None and fit_e.ok and fit_e.matrix is not None and undistorted:
        F = fundamental_from_essential(fit_e.matrix, np.array(cams[0]["K"]), np.array(cams[1]["K"]))
        return F / np.linalg.norm(F), fit_e
    if fit_f is not None and fit_f.ok and fit_f.matrix is not None:
        return np.array(fit_f.matrix), fit_f
    return None, None


def result_figures(result: TwoViewResult, image1: Any, image2: Any) -> dict[str, np.ndarray]:
    """The standard pictures of a result, by name: matches, epilines, coverage, depth, residuals.

    Args:
        result: what ``analyze`` returned for these images.
        image1, image2: the images as given to ``analyze`` (arrays).

    Returns:
        {name: BGR uint8 image}; "epilines" and "residuals" only when a model was found, "depth"
        (``viz.depth``) only when the planar test compared a homography with F / E.
    """
    F, fit = display_model(result)
    m = result.matches
    inliers = None if fit is None else np.asarray(fit.inliers)
    if inliers is not None and inliers.shape != (len(m),):
        inliers = None
    mask = np.zeros(len(m), dtype=bool) if inliers is None else inliers
    out = {"matches": draw_matches(image1, image2, m.pts1, m.pts2, mask)}
    if F is not None:
        out["epilines"] = draw_epilines(image1, image2, F, m.pts1, m.pts2, mask)
    out["coverage"] = draw_coverage(image1, m.pts1, mask)
    depth = depth_figure(result, image2, F)
    if depth is not None:
        out["depth"] = depth
    if fit is not None:
        title = f"{fit.kind} Sampson distance (px)"
        out["residuals"] = draw_residual_histogram(np.asarray(fit.residuals), fit.threshold_px, title=title)
    return out
