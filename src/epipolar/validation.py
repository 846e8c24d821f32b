"""One place to validate array arguments, so every message has the same form.

Each ``check_*`` returns a clean float64 array (a copy when needed) or raises ``InputError`` naming the
argument, the expected shape or value and what was found.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from epipolar.errors import InputError


def _as_float_array(value: Any, name: str) -> np.ndarray:
    if isinstance(value, (str, bytes)) or value is None:
        raise InputError(f"{name}: expected a numeric array, got {type(value).__name__}")
    try:
        array = np.asarray(value)
    except Exception as exc:  # ragged lists and the like
        raise InputError(f"{name}: expected a numeric array, could not convert ({exc})") from None
    if array.dtype == object or not (
        np.issubdtype(array.dtype, np.number) or np.issubdtype(array.dtype, np.bool_)
    ):
        raise InputError(f"{name}: expected a numeric array, got dtype {array.dtype}")
    if np.iscomplexobj(array):
        raise InputError(f"{name}: expected real numbers, got dtype {array.dtype}")
    return np.ascontiguousarray(array, dtype=np.float64)


def check_points(pts: Any, name: str = "pts", min_count: int = 0) -> np.ndarray:
    """Validate pixel points.

    Args:
        pts: array-like of shape (N, 2), pixel (x, y).
        name: argument name used in the error message.
        min_count: smallest acceptable N.

    Returns:
        (N, 2) float64 C-contiguous array.
    """
    array = _as_float_array(pts, name)
    if array.ndim != 2 or array.shape[1] != 2:
        raise InputError(f"{name}: expected shape (N, 2), got {array.shape}")
    if not np.all(np.isfinite(array)):
        bad = int(np.count_nonzero(~np.isfinite(array).all(axis=1)))
        raise InputError(f"{name}: expected finite coordinates, found {bad} row(s) with NaN or inf")
    if array.shape[0] < min_count:
        raise InputError(f"{name}: expected at least {min_count} points, got {array.shape[0]}")
    return array


def check_point_pair(pts1: Any, pts2: Any, min_count: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Validate corresponding points ``pts1[i] <-> pts2[i]``: both (N, 2), same N, finite."""
    a = check_points(pts1, "pts1")
    b = check_points(pts2, "pts2")
    if a.shape[0] != b.shape[0]:
        raise InputError(f"pts1, pts2: expected the same number of points, got {a.shape[0]} and {b.shape[0]}")
    if a.shape[0] < min_count:
        raise InputError(f"pts1, pts2: expected at least {min_count} correspondences, got {a.shape[0]}")
    return a, b


def check_matrix(value: Any, name: str, shape: tuple[int, ...] = (3, 3)) -> np.ndarray:
    """Validate a finite matrix of a fixed shape; returns a float64 copy."""
    array = _as_float_array(value, name)
    if array.shape != tuple(shape):
        raise InputError(f"{name}: expected shape {tuple(shape)}, got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise InputError(f"{name}: expected finite values, found NaN or inf")
    return array.copy()


def check_intrinsics(value: Any, name: str = "K") -> np.ndarray:
    """Validate a pinhole intrinsic matrix ``[[fx, s, cx], [0, fy, cy], [0, 0, 1]]``.

    Focal lengths must be positive; the last row must be (0, 0, 1) (a K scaled by a constant is
    rescaled to that form).
    """
    K = check_matrix(value, name, (3, 3))
    if abs(K[2, 2]) < 1e-12:
        raise InputError(f"{name}: expected K[2, 2] = 1, got {K[2, 2]:g}")
    K = K / K[2, 2]
    if abs(K[2, 0]) > 1e-9 or abs(K[2, 1]) > 1e-9 or abs(K[1, 0]) > 1e-9:
        raise InputError(f"{name}: expected an upper-triangular K with last row (0, 0, 1), got {K.tolist()}")
    if K[0, 0] <= 0 or K[1, 1] <= 0:
        raise InputError(f"{name}: expected positive focal lengths, got fx={K[0, 0]:g}, fy={K[1, 1]:g}")
    return K


def check_positive(value: Any, name: str, allow_zero: bool = False) -> float:
    """Validate a finite positive scalar (a threshold, a size)."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected a number, got {value!r}") from None
    if not np.isfinite(number) or number < 0 or (number == 0 and not allow_zero):
        bound = ">= 0" if allow_zero else "> 0"
        raise InputError(f"{name}: expected a finite number {bound}, got {value!r}")
    return number
