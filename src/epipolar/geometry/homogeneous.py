"""Homogeneous coordinates, the cross-product matrix and Hartley normalization (pure NumPy).

Conventions (docs/conventions.md): points are rows, ``(N, D)`` float64; pixel points are ``(N, 2)``
``(x, y)`` with pixel centres at integer coordinates (OpenCV).
"""

from __future__ import annotations

import numpy as np

from epipolar.errors import InputError
from epipolar.validation import check_matrix, check_points


def _check_rows(value: object, name: str, expected: str, min_cols: int) -> np.ndarray:
    # check_matrix wants a fixed shape; here only the number of dimensions is fixed.
    try:
        shape = np.shape(value) if not isinstance(value, (str, bytes)) else ()
    except ValueError:  # ragged nested lists
        shape = ()
    if len(shape) != 2 or shape[1] < min_cols:
        raise InputError(f"{name}: expected shape {expected}, got {shape}")
    return check_matrix(value, name, shape)


def to_homogeneous(pts: np.ndarray) -> np.ndarray:
    """Append a coordinate 1 to every point.

    Parameters
    ----------
    pts : array_like, shape (N, D)
        Finite Euclidean points, one per row (any frame, any unit).

    Returns
    -------
    numpy.ndarray, shape (N, D + 1)
        ``[pts, 1]`` as float64.

    Examples
    --------
    >>> to_homogeneous([[2.0, 3.0]])
    array([[2., 3., 1.]])
    """
    pts = _check_rows(pts, "pts", "(N, D) with D >= 1", min_cols=1)
    return np.hstack([pts, np.ones((pts.shape[0], 1))])


def from_homogeneous(pts_h: np.ndarray) -> np.ndarray:
    """Divide by the last coordinate and drop it.

    Parameters
    ----------
    pts_h : array_like, shape (N, D + 1)
        Finite homogeneous points, one per row, D >= 1.

    Returns
    -------
    numpy.ndarray, shape (N, D)
        Euclidean points. Rows whose last coordinate is 0 (points at infinity) come out as +-inf
        (0 where the numerator is 0 too), without a RuntimeWarning.

    Examples
    --------
    >>> from_homogeneous([[4.0, 6.0, 2.0]])
    array([[2., 3.]])
    """
    pts_h = _check_rows(pts_h, "pts_h", "(N, D + 1) with D >= 1", min_cols=2)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = pts_h[:, :-1] / pts_h[:, -1:]
    # 0 / 0 would be NaN; a zero coordinate of a point at infinity stays 0.
    return np.where(pts_h[:, :-1] == 0, 0.0, out)


def skew(v: np.ndarray) -> np.ndarray:
    """Cross-product matrix ``[v]x`` (Hartley & Zisserman A4.5), so that ``skew(a) @ b == cross(a, b)``.

    Parameters
    ----------
    v : array_like, shape (3,)
        Finite 3-vector.

    Returns
    -------
    numpy.ndarray, shape (3, 3)
        Antisymmetric matrix.

    Examples
    --------
    >>> skew([1.0, 2.0, 3.0]) @ [4.0, 5.0, 6.0]
    array([-3.,  6., -3.])
    """
    x, y, z = check_matrix(v, "v", (3,))
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def hartley_normalize(pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Translate and scale points so the centroid is 0 and the mean distance to it is sqrt(2).

    This conditioning makes the DLT / 8-point systems well posed (Hartley & Zisserman 4.4.4, 11.2).

    Parameters
    ----------
    pts : array_like, shape (N, 2)
        Finite pixel points ``(x, y)``, N >= 1.

    Returns
    -------
    pts_n : numpy.ndarray, shape (N, 2)
        Normalized points, ``pts_n = from_homogeneous(to_homogeneous(pts) @ T.T)``.
    T : numpy.ndarray, shape (3, 3)
        Similarity ``[[s, 0, -s cx], [0, s, -s cy], [0, 0, 1]]`` from pixels to normalized coordinates.
        When all points coincide the scale ``s`` is 1 (only the translation is applied).
    """
    pts = check_points(pts, "pts", min_count=1)
    centroid = pts.mean(axis=0)
    centred = pts - centroid
    mean_dist = float(np.mean(np.hypot(centred[:, 0], centred[:, 1])))
    # Identical points leave rounding noise in `centred`; scaling that up would be meaningless.
    tiny = 1e-12 * max(1.0, float(np.max(np.abs(centroid))))
    scale = np.sqrt(2.0) / mean_dist if mean_dist > tiny else 1.0
    T = np.array(
        [
            [scale, 0.0, -scale * centroid[0]],
            [0.0, scale, -scale * centroid[1]],
            [0.0, 0.0, 1.0],
        ]
    )
    return centred * scale, T
