"""Pictures of rectified stereo: the pair with horizontal guide lines, and colour-mapped disparity."""

from __future__ import annotations

import cv2
import numpy as np

from epipolar.errors import InputError
from epipolar.viz._common import as_bgr, check_int, fmt, put_text, side_by_side
from epipolar.viz.twoview import palette

_COLORMAP = cv2.COLORMAP_TURBO
_LEGEND_WIDTH = 70


def draw_rectified_pair(left: np.ndarray, right: np.ndarray, step: int = 32) -> np.ndarray:
    """Rectified images side by side with horizontal lines every ``step`` px across both.

    After a good rectification a scene point sits on the same row in both images, so each guide line
    must cross the same features left and right.

    Args:
        left, right: (H, W) or (H, W, 3) uint8 images of the same height.
        step: spacing of the lines in px (>= 1); the first line is at row ``step // 2``.

    Returns:
        (H, W_left + W_right, 3) uint8 BGR.
    """
    a, b = as_bgr(left, "left"), as_bgr(right, "right")
    step = check_int(step, "step")
    if a.shape[0] != b.shape[0]:
        heights = f"{a.shape[0]} and {b.shape[0]}"
        raise InputError(f"left, right: expected images of the same height, got {heights}")
    out = side_by_side(a, b)
    rows = list(range(step // 2, out.shape[0], step))
    for y, color in zip(rows, palette(max(len(rows), 1)), strict=False):
        cv2.line(out, (0, y), (out.shape[1] - 1, y), color, 1)
    return out


def disparity_colors(disparity: np.ndarray, vmin: float, vmax: float) -> np.ndarray:
    """(H, W, 3) uint8 BGR of a disparity map through the colour map, invalid pixels black."""
    valid = np.isfinite(disparity)
    span = vmax - vmin
    scaled = np.where(valid, (disparity - vmin) / span, 0.0)
    levels = np.clip(np.round(scaled * 255.0), 0, 255).astype(np.uint8)
    out = cv2.applyColorMap(levels, _COLORMAP)
    out[~valid] = 0
    return out


def draw_disparity(
    disparity: np.ndarray,
    vmin: float | None = None,
    vmax: float | None = None,
    legend: bool = True,
) -> np.ndarray:
    """Colour-mapped disparity (turbo: blue = far / small, red = near / large), invalid pixels black.

    Args:
        disparity: (H, W) float disparity in px; NaN or inf marks an invalid pixel.
        vmin, vmax: disparities mapped to the two ends of the colour map; default the 1st and 99th
            percentiles of the valid pixels. Values outside are clipped.
        legend: append a colour bar with its values on the right.

    Returns:
        (H, W, 3) uint8 BGR, or (H, W + 70, 3) with the legend.
    """
    if not isinstance(disparity, np.ndarray) or disparity.ndim != 2 or disparity.size == 0:
        shape = getattr(disparity, "shape", type(disparity).__name__)
        raise InputError(f"disparity: expected a non-empty (H, W) float array, got {shape}")
    if not (np.issubdtype(disparity.dtype, np.floating) or np.issubdtype(disparity.dtype, np.integer)):
        raise InputError(f"disparity: expected a float array, got dtype {disparity.dtype}")
    disp = disparity.astype(np.float64)
    valid = disp[np.isfinite(disp)]
    lo = float(np.percentile(valid, 1)) if vmin is None and len(valid) else vmin
    hi = float(np.percentile(valid, 99)) if vmax is None and len(valid) else vmax
    lo = 0.0 if lo is None else lo
    hi = lo + 1.0 if hi is None else hi
    for name, value in (("vmin", lo), ("vmax", hi)):
        if not np.isfinite(value):
            raise InputError(f"{name}: expected a finite number, got {value!r}")
    if hi <= lo:
        if vmin is not None and vmax is not None:
            raise InputError(f"vmin, vmax: expected vmin < vmax, got {vmin!r} and {vmax!r}")
        hi = lo + 1.0  # a constant map
    image = disparity_colors(disp, lo, hi)
    if not legend:
        return image
    height = image.shape[0]
    bar = np.full((height, _LEGEND_WIDTH, 3), 255, dtype=np.uint8)
    top, bottom = 22, max(height - 10, 23)
    put_text(bar, "px", (8, 14), 0.4, (0, 0, 0))
    ramp = np.linspace(255, 0, bottom - top).astype(np.uint8)[:, None]
    colors = cv2.applyColorMap(ramp, _COLORMAP)  # (n, 1, 3), top = vmax
    bar[top:bottom, 6:20] = colors
    for k in range(5):
        y = int(round(top + (bottom - top - 1) * k / 4))
        value = hi - (hi - lo) * k / 4
        cv2.line(bar, (20, y), (24, y), (0, 0, 0), 1)
        put_text(bar, fmt(value), (26, min(max(y + 4, 12), height - 2)), 0.38, (0, 0, 0))
    return np.hstack([image, bar])
