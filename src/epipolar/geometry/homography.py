"""Homography helpers: applying H and its transfer errors (pure NumPy)."""

from __future__ import annotations

import numpy as np

from epipolar.validation import check_matrix, check_point_pair, check_points


def apply_homography(H: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Map pixel points through a homography.

    Args:
        H: (3, 3) with ``x2 ~ H x1``.
        pts: (N, 2) pixel (x, y) in image 1.

    Returns:
        (N, 2) pixel (x, y) in image 2; inf where a point maps to infinity.
    """
    H = check_matrix(H, "H")
    pts = check_points(pts, "pts")
    mapped = pts @ H[:, :2].T + H[:, 2]
    w = mapped[:, 2:3]
    with np.errstate(divide="ignore", invalid="ignore"):
        out = mapped[:, :2] / w
    out[~np.isfinite(out).all(axis=1)] = np.inf
    return out


def transfer_distance(H: np.ndarray, pts1: np.ndarray, pts2: np.ndarray) -> np.ndarray:
    """Forward transfer distance ``|x2 - H x1|`` in image-2 pixels, shape (N,)."""
    pts1, pts2 = check_point_pair(pts1, pts2)
    with np.errstate(invalid="ignore"):
        distance = np.linalg.norm(apply_homography(H, pts1) - pts2, axis=1)
    return np.where(np.isfinite(distance), distance, np.inf)


def symmetric_transfer_distance(H: np.ndarray, pts1: np.ndarray, pts2: np.ndarray) -> np.ndarray:
    """RMS of the forward and backward transfer distances, px, shape (N,).

    ``sqrt((|x2 - H x1|^2 + |x1 - H^-1 x2|^2) / 2)`` (Hartley & Zisserman 4.2.2, symmetric transfer
    error), inf when H is singular. Taking the RMS keeps it comparable to one-image pixel distances.
    """
    H = check_matrix(H, "H")
    pts1, pts2 = check_point_pair(pts1, pts2)
    try:
        H_inv = np.linalg.inv(H)
    except np.linalg.LinAlgError:
        return np.full(pts1.shape[0], np.inf)
    forward = transfer_distance(H, pts1, pts2)
    backward = transfer_distance(H_inv, pts2, pts1)
    with np.errstate(over="ignore", invalid="ignore"):
        distance = np.sqrt((forward**2 + backward**2) / 2.0)
    return np.where(np.isfinite(distance), distance, np.inf)


def homography_sampson_distance(H: np.ndarray, pts1: np.ndarray, pts2: np.ndarray) -> np.ndarray:
    """First-order geometric (Sampson) distance of correspondences to a homography, px, shape (N,).

    The distance in the joint 4D space ``(x1, y1, x2, y2)`` that the pair must move to satisfy
    ``x2 ~ H x1`` (Hartley & Zisserman 4.2.6), the same kind of quantity as the Sampson distance of F.
    It has two degrees of freedom where F's has one, which matters when comparing inlier counts.
    """
    H = check_matrix(H, "H")
    pts1, pts2 = check_point_pair(pts1, pts2)
    x1h = np.column_stack([pts1, np.ones(len(pts1))])
    p, q, r = (x1h @ H.T).T
    x2, y2 = pts2[:, 0], pts2[:, 1]
    # Algebraic error eps = (x2 r - p, y2 r - q) and its Jacobian J (2 x 4) in (x1, y1, x2, y2).
    eps = np.stack([x2 * r - p, y2 * r - q], axis=1)
    J = np.zeros((len(pts1), 2, 4))
    J[:, 0, 0] = x2 * H[2, 0] - H[0, 0]
    J[:, 0, 1] = x2 * H[2, 1] - H[0, 1]
    J[:, 0, 2] = r
    J[:, 1, 0] = y2 * H[2, 0] - H[1, 0]
    J[:, 1, 1] = y2 * H[2, 1] - H[1, 1]
    J[:, 1, 3] = r
    JJt = J @ J.transpose(0, 2, 1)
    a, b, d = JJt[:, 0, 0], JJt[:, 0, 1], JJt[:, 1, 1]
    det = a * d - b * b
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        # eps^T (J J^T)^-1 eps with the closed-form inverse of a symmetric 2x2 matrix.
        squared = (d * eps[:, 0] ** 2 - 2 * b * eps[:, 0] * eps[:, 1] + a * eps[:, 1] ** 2) / det
        distance = np.sqrt(np.maximum(squared, 0.0))
    return np.where(np.isfinite(distance) & (det > 0), distance, np.inf)
