"""Pictures of stereo results: a rectified pair with horizontal lines, a colour-mapped disparity map."""

from __future__ import annotations

import cv2
import numpy as np

from epipolar.errors import InputError

_LINE_COLORS = ((0, 255, 0), (0, 200, 255), (255, 128, 0), (255, 0, 255))


def _bgr(image: np.ndarray, name: str) -> np.ndarray:
    array = np.asarray(image)
    if array.dtype != np.uint8 or array.ndim not in (2, 3) or (array.ndim == 3 and array.shape[2] != 3):
        raise InputError(
            f"{name}: expected a (H, W) or (H, W, 3) uint8 image, got {array.shape} {array.dtype}"
        )
    return cv2.cvtColor(array, cv2.COLOR_GRAY2BGR) if array.ndim == 2 else array


def draw_rectified_pair(left: np.ndarray, right: np.ndarray, step: int = 32) -> np.ndarray:
    """Side-by-side BGR uint8 image of a rectified pair with horizontal lines every ``step`` px.

    On a well rectified pair a scene point lies on the same line in both halves. ``left`` and
    ``right`` are (H, W) or (H, W, 3) uint8; the shorter one is padded with black at the bottom.
    """
    if step < 1:
        raise InputError(f"step: expected a positive number of px, got {step}")
    a, b = _bgr(left, "left"), _bgr(right, "right")
    height = max(a.shape[0], b.shape[0])
    a = cv2.copyMakeBorder(a, 0, height - a.shape[0], 0, 0, cv2.BORDER_CONSTANT, value=(0, 0, 0))
    b = cv2.copyMakeBorder(b, 0, height - b.shape[0], 0, 0, cv2.BORDER_CONSTANT, value=(0, 0, 0))
    canvas = np.hstack([a, b])
    for i, y in enumerate(range(step // 2, height, step)):
        cv2.line(canvas, (0, y), (canvas.shape[1] - 1, y), _LINE_COLORS[i % len(_LINE_COLORS)], 1)
    return canvas


def draw_disparity(
    disparity: np.ndarray, vmin: float | None = None, vmax: float | None = None, legend: bool = True
) -> np.ndarray:
    """Colour-mapped disparity (turbo: far blue, near red), BGR uint8; invalid (NaN / inf) black.

    Args:
        disparity: (H, W) float px, NaN where invalid.
        vmin, vmax: disparities mapped to the ends of the colour map (default: 1st / 99th percentile of
            the valid values).
        legend: append a vertical colour bar with the vmin / vmax values on the right.
    """
    d = np.asarray(disparity, dtype=np.float32)
    if d.ndim != 2 or d.size == 0:
        raise InputError(f"disparity: expected shape (H, W), got {d.shape}")
    valid = np.isfinite(d)
    if vmin is None or vmax is None:
        lo, hi = np.percentile(d[valid], [1, 99]) if valid.any() else (0.0, 1.0)
        vmin = float(lo) if vmin is None else vmin
        vmax = float(hi) if vmax is None else vmax
    span = max(float(vmax) - float(vmin), 1e-6)
    scaled = np.clip((np.where(valid, d, vmin) - vmin) / span * 255.0, 0, 255).astype(np.uint8)
    image = cv2.applyColorMap(scaled, cv2.COLORMAP_TURBO)
    image[~valid] = 0
    if not legend:
        return image
    height = image.shape[0]
    bar_width = max(12, image.shape[1] // 40)
    ramp = np.linspace(255, 0, height).astype(np.uint8)[:, None].repeat(bar_width, axis=1)
    bar = cv2.applyColorMap(ramp, cv2.COLORMAP_TURBO)
    text_width = 8 * max(len(f"{vmax:.1f}"), len(f"{vmin:.1f}")) + 8
    panel = np.zeros((height, bar_width + text_width, 3), np.uint8)
    panel[:, :bar_width] = bar
    scale = 0.4 if height < 400 else 0.6
    for label, y in ((f"{vmax:.1f}", 14), (f"{vmin:.1f}", height - 4)):
        cv2.putText(panel, label, (bar_width + 3, y), cv2.FONT_HERSHEY_SIMPLEX, scale, (255, 255, 255), 1)
    return np.hstack([image, panel])
