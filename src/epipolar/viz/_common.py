"""Helpers shared by the drawing modules: input checks, resizing, line clipping, text."""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np

from epipolar.errors import InputError
from epipolar.io.images import load_image
from epipolar.validation import check_integer

#: BGR colours used by every figure (OpenCV order).
INLIER = (60, 190, 40)
OUTLIER = (40, 40, 230)
THRESHOLD = (0, 0, 255)
TEXT = (20, 20, 20)
BACKGROUND = (255, 255, 255)
GRID = (220, 220, 220)


def as_bgr(image: Any, name: str) -> np.ndarray:
    """A uint8 BGR copy of an image array (grey is expanded); bad input raises ``ImageError``."""
    if not isinstance(image, np.ndarray):
        raise InputError(f"{name}: expected an image array, got {type(image).__name__}")
    loaded = load_image(image, name)
    if loaded.ndim == 2:
        loaded = cv2.cvtColor(loaded, cv2.COLOR_GRAY2BGR)
    return loaded


def fit_width(image: np.ndarray, max_width: int | None) -> tuple[np.ndarray, tuple[float, float]]:
    """Downscale (INTER_AREA) so the width is at most ``max_width``; returns the image and (sx, sy).

    The scale is per axis because each side is rounded on its own; a point maps as
    ``u = s (x + 0.5) - 0.5`` (docs/conventions.md).
    """
    height, width = image.shape[:2]
    if max_width is None or width <= max_width:
        return image, (1.0, 1.0)
    new_w = int(max_width)
    new_h = max(1, round(height * new_w / width))
    resized = cv2.resize(image, (new_w, new_h), interpolation=cv2.INTER_AREA)
    return resized, (new_w / width, new_h / height)


def scale_points(pts: np.ndarray, scale: tuple[float, float]) -> np.ndarray:
    """Pixel points of the original image mapped to the resized one."""
    s = np.asarray(scale, dtype=np.float64)
    return s * (pts + 0.5) - 0.5


def check_mask(mask: Any, n: int, name: str = "inliers") -> np.ndarray:
    """A (N,) bool mask; None means all True."""
    if mask is None:
        return np.ones(n, dtype=bool)
    array = np.asarray(mask)
    if array.shape != (n,) or array.dtype != np.bool_:
        raise InputError(f"{name}: expected a ({n},) bool mask, got shape {array.shape} dtype {array.dtype}")
    return array


def check_int(value: Any, name: str, minimum: int = 1) -> int:
    """An integer drawing parameter >= ``minimum`` (``validation.check_integer``)."""
    return check_integer(value, name, minimum)


def clip_line(line: np.ndarray, width: int, height: int) -> tuple[np.ndarray, np.ndarray] | None:
    """End points of the line ``a x + b y + c = 0`` in the image box ``[-0.5, W - 0.5] x [-0.5, H - 0.5]``.

    Returns None when the line misses the image or is undefined (``a = b = 0``).
    """
    a, b, c = (float(v) for v in line)
    x0, y0, x1, y1 = -0.5, -0.5, width - 0.5, height - 0.5
    found: list[tuple[float, float]] = []
    if abs(b) > 1e-12:
        for x in (x0, x1):
            y = -(a * x + c) / b
            if y0 <= y <= y1:
                found.append((x, y))
    if abs(a) > 1e-12:
        for y in (y0, y1):
            x = -(b * y + c) / a
            if x0 <= x <= x1:
                found.append((x, y))
    if len(found) < 2:
        return None
    pts = np.array(found)
    # The two points farthest apart (corners can be found twice).
    dist = np.linalg.norm(pts[:, None] - pts[None], axis=2)
    i, j = np.unravel_index(int(np.argmax(dist)), dist.shape)
    if dist[i, j] <= 0:
        return None
    return pts[i], pts[j]


def side_by_side(left: np.ndarray, right: np.ndarray, gap: int = 0) -> np.ndarray:
    """Two BGR images next to each other, top-aligned, padded with black to the taller height."""
    height = max(left.shape[0], right.shape[0])
    canvas = np.zeros((height, left.shape[1] + gap + right.shape[1], 3), dtype=np.uint8)
    canvas[: left.shape[0], : left.shape[1]] = left
    canvas[: right.shape[0], left.shape[1] + gap :] = right
    return canvas


def put_text(image: np.ndarray, text: str, org: tuple[int, int], scale: float = 0.45, color=TEXT) -> None:
    cv2.putText(image, text, org, cv2.FONT_HERSHEY_SIMPLEX, scale, color, 1, cv2.LINE_AA)


def fmt(value: float) -> str:
    return f"{value:.3g}"


def to_px(point: np.ndarray) -> tuple[int, int]:
    """OpenCV drawing wants integer pixel centres."""
    return int(round(float(point[0]))), int(round(float(point[1])))
