"""Reference minimal and linear solvers for F (pure NumPy).

These are the textbook algorithms, used to test the robust backends and as a readable baseline; the
pipeline itself runs OpenCV / PoseLib RANSAC (estimation/fits.py).
"""

from __future__ import annotations

import numpy as np

from epipolar.errors import InputError
from epipolar.geometry.epipolar import enforce_rank2, normalize_up_to_scale
from epipolar.geometry.homogeneous import hartley_normalize
from epipolar.validation import check_point_pair

# A cubic root counts as real when its imaginary part is this small relative to its size: double
# roots split into complex pairs of that order through rounding.
_REAL_ROOT_TOL = 1e-8


def _design_matrix(pts1: np.ndarray, pts2: np.ndarray) -> np.ndarray:
    # One row per correspondence of x2^T F x1 = 0, linear in F flattened row-major (H&Z 11.1).
    x1, y1 = pts1[:, 0], pts1[:, 1]
    x2, y2 = pts2[:, 0], pts2[:, 1]
    one = np.ones_like(x1)
    return np.stack([x2 * x1, x2 * y1, x2, y2 * x1, y2 * y1, y2, x1, y1, one], axis=1)


def _null_space(A: np.ndarray, dim: int) -> list[np.ndarray]:
    # Right singular vectors of the `dim` smallest singular values (full_matrices for N < 9 rows).
    _, _, Vt = np.linalg.svd(A, full_matrices=True)
    return [Vt[-1 - k].reshape(3, 3) for k in range(dim)]


def eight_point(pts1: np.ndarray, pts2: np.ndarray) -> np.ndarray:
    """Normalized 8-point algorithm (Hartley & Zisserman algorithm 11.1).

    Hartley normalization of each image, least-squares null vector of the linear system (exact for
    N = 8), rank-2 projection, then denormalization.

    Parameters
    ----------
    pts1, pts2 : array_like, shape (N, 2)
        Corresponding pixel points ``(x, y)`` in images 1 and 2, N >= 8.

    Returns
    -------
    numpy.ndarray, shape (3, 3)
        F with ``x2^T F x1 = 0`` and rank 2, normalized with :func:`normalize_up_to_scale`. Degenerate
        configurations (all points identical, collinear, planar scenes) give a valid-looking but
        meaningless F: the caller judges the configuration, not this solver.
    """
    pts1, pts2 = check_point_pair(pts1, pts2, min_count=8)
    p1, T1 = hartley_normalize(pts1)
    p2, T2 = hartley_normalize(pts2)
    (F_n,) = _null_space(_design_matrix(p1, p2), 1)
    # Rank 2 is enforced in normalized coordinates, where the Frobenius norm is meaningful (H&Z 11.2).
    F_n = enforce_rank2(F_n)
    return normalize_up_to_scale(T2.T @ F_n @ T1)


def seven_point(pts1: np.ndarray, pts2: np.ndarray) -> list[np.ndarray]:
    """Seven-point algorithm (Hartley & Zisserman 11.1.2).

    The 7 equations leave a pencil ``a F1 + (1 - a) F2``; ``det = 0`` is a cubic in ``a`` whose real
    roots give 1 or 3 fundamental matrices.

    Parameters
    ----------
    pts1, pts2 : array_like, shape (7, 2)
        Exactly 7 corresponding pixel points ``(x, y)`` in images 1 and 2.

    Returns
    -------
    list of numpy.ndarray, each of shape (3, 3)
        The 1 or 3 solutions, each rank 2 and normalized with :func:`normalize_up_to_scale`, in no
        meaningful order. Empty only in the degenerate case where every member of the pencil is
        singular (e.g. all points identical).
    """
    pts1, pts2 = check_point_pair(pts1, pts2, min_count=7)
    if pts1.shape[0] != 7:
        raise InputError(f"pts1, pts2: expected exactly 7 correspondences, got {pts1.shape[0]}")
    p1, T1 = hartley_normalize(pts1)
    p2, T2 = hartley_normalize(pts2)
    F1, F2 = _null_space(_design_matrix(p1, p2), 2)

    # det(a F1 + (1 - a) F2) is a cubic in a: sampling it at 4 points determines it exactly.
    samples = np.array([-1.0, 0.0, 1.0, 2.0])
    dets = [np.linalg.det(a * F1 + (1.0 - a) * F2) for a in samples]
    coeffs = np.linalg.solve(np.vander(samples, 4), dets)
    # A vanishing leading coefficient means a = inf is a root, i.e. F1 - F2 itself is singular.
    scale = np.max(np.abs(coeffs))
    solutions = []
    if scale == 0:  # every member of the pencil is singular: no isolated solution
        return solutions
    if abs(coeffs[0]) <= 1e-12 * scale:
        solutions.append(F1 - F2)
        coeffs = coeffs[1:]
    roots = np.roots(coeffs)
    real = np.sort(roots[np.abs(roots.imag) <= _REAL_ROOT_TOL * np.maximum(1.0, np.abs(roots))].real)
    solutions.extend(a * F1 + (1.0 - a) * F2 for a in real)
    return [normalize_up_to_scale(T2.T @ enforce_rank2(F_n) @ T1) for F_n in solutions]
