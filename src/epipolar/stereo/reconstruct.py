"""3D from a disparity map of a rectified pair: depth, coloured points, 16-bit depth images.

Geometry (docs/conventions.md): left rectified camera with focal ``f`` (px), principal point
``(cx, cy)``; the right camera sits ``baseline`` to its right; ``doffs = cx_right - cx_left`` in px
(0 after OpenCV's ``stereoRectify`` with CALIB_ZERO_DISPARITY, 32.8 on Middlebury's Motorcycle).
Depth of a left pixel with disparity ``d``: ``Z = f * baseline / (d + doffs)`` in the baseline's unit
(Middlebury's formula); ``X = (x - cx) Z / f``, ``Y = (y - cy) Z / f``. The same numbers come from
OpenCV's ``Q`` matrix (``stereoRectify``) through ``cv2.reprojectImageTo3D``.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from epipolar.errors import InputError

#: Units a baseline can be given in, and their size in mm.
UNIT_MM = {"mm": 1.0, "cm": 10.0, "m": 1000.0}


@dataclass(frozen=True)
class RectifiedGeometry:
    """What turns disparity into depth for a rectified pair.

    Attributes:
        focal: f in px (same in x and y after rectification).
        cx, cy: principal point of the left rectified image, px.
        baseline: distance between the optical centres, in ``unit``.
        doffs: ``cx_right - cx_left`` in px.
        unit: ``"mm"``, ``"cm"`` or ``"m"``, the unit of baseline and of the depth.
    """

    focal: float
    cx: float
    cy: float
    baseline: float
    doffs: float = 0.0
    unit: str = "m"

    def __post_init__(self) -> None:
        if not (np.isfinite(self.focal) and self.focal > 0):
            raise InputError(f"focal: expected a positive number of px, got {self.focal}")
        if not (np.isfinite(self.baseline) and self.baseline > 0):
            raise InputError(f"baseline: expected a positive length, got {self.baseline}")
        if self.unit not in UNIT_MM:
            raise InputError(f"unit: expected one of {sorted(UNIT_MM)}, got {self.unit!r}")

    @classmethod
    def from_q(cls, Q: np.ndarray, unit: str = "m") -> RectifiedGeometry:
        """From OpenCV's (4, 4) ``Q`` of ``stereoRectify`` (``Q[3, 2] = -1 / Tx``, ``Tx = -baseline``)."""
        Q = np.asarray(Q, dtype=np.float64)
        if Q.shape != (4, 4) or not np.isfinite(Q).all() or Q[3, 2] == 0:
            raise InputError(f"Q: expected a finite (4, 4) reprojection matrix with Q[3, 2] != 0, got {Q}")
        baseline = 1.0 / Q[3, 2]
        sign = 1.0 if baseline > 0 else -1.0  # a rig calibrated right-to-left has negative Tx
        return cls(
            focal=float(Q[2, 3]),
            cx=float(-Q[0, 3]),
            cy=float(-Q[1, 3]),
            baseline=float(abs(baseline)),
            doffs=float(sign * Q[3, 3] / Q[3, 2]),
            unit=unit,
        )

    def q(self) -> np.ndarray:
        """The (4, 4) ``Q`` matrix of this geometry, for ``cv2.reprojectImageTo3D``."""
        return np.array(
            [
                [1.0, 0.0, 0.0, -self.cx],
                [0.0, 1.0, 0.0, -self.cy],
                [0.0, 0.0, 0.0, self.focal],
                [0.0, 0.0, 1.0 / self.baseline, self.doffs / self.baseline],
            ]
        )


def depth_from_disparity(
    disparity: np.ndarray, geometry: RectifiedGeometry, z_range: tuple[float, float] | None = None
) -> np.ndarray:
    """Depth map (H, W) float32 in ``geometry.unit``; NaN where the disparity is invalid, where
    ``d + doffs <= 0`` (at or beyond infinity) and outside ``z_range = (z_min, z_max)`` when given."""
    if not isinstance(geometry, RectifiedGeometry):
        raise InputError(f"geometry: expected a RectifiedGeometry, got {type(geometry).__name__}")
    d = np.asarray(disparity, dtype=np.float32)
    if d.ndim != 2:
        raise InputError(f"disparity: expected shape (H, W), got {d.shape}")
    shifted = d + np.float32(geometry.doffs)
    with np.errstate(divide="ignore", invalid="ignore"):
        depth = np.float32(geometry.focal * geometry.baseline) / shifted
    depth[~(shifted > 0)] = np.nan  # also NaN disparities
    if z_range is not None:
        depth[~((depth >= z_range[0]) & (depth <= z_range[1]))] = np.nan
    return depth.astype(np.float32)


def points_from_disparity(
    disparity: np.ndarray,
    geometry: RectifiedGeometry,
    image: np.ndarray | None = None,
    z_range: tuple[float, float] | None = None,
    use_q: bool = False,
) -> tuple[np.ndarray, np.ndarray | None]:
    """3D points of the valid pixels in the left rectified camera frame (x right, y down, z forward).

    Args:
        disparity: (H, W) float32 px, NaN invalid.
        geometry: RectifiedGeometry.
        image: (H, W) or (H, W, 3) BGR uint8 left image for the colours, optional.
        z_range: keep points with z_min <= Z <= z_max.
        use_q: compute with ``cv2.reprojectImageTo3D(disparity, Q)`` instead of the closed form.

    Returns:
        points (N, 3) float32 in ``geometry.unit`` (row-major pixel order) and colours (N, 3) uint8 RGB
        (None without ``image``).
    """
    depth = depth_from_disparity(disparity, geometry, z_range)
    valid = np.isfinite(depth)
    if use_q:
        d = np.where(valid, disparity, 0).astype(np.float32)
        xyz = cv2.reprojectImageTo3D(d, geometry.q().astype(np.float32))
        points = xyz[valid]
    else:
        ys, xs = np.nonzero(valid)
        z = depth[valid]
        points = np.stack(
            [(xs - geometry.cx) * z / geometry.focal, (ys - geometry.cy) * z / geometry.focal, z], axis=1
        )
    colors = None
    if image is not None:
        if image.shape[:2] != depth.shape:
            raise InputError(f"image: expected the disparity's size {depth.shape}, got {image.shape[:2]}")
        rgb = image[..., ::-1] if image.ndim == 3 else np.repeat(image[..., None], 3, axis=2)
        colors = np.ascontiguousarray(rgb[valid], dtype=np.uint8)
    return points.astype(np.float32), colors


def depth_to_png16(depth: np.ndarray, unit: str) -> np.ndarray:
    """(H, W) uint16 depth in mm (rounded) for a 16-bit PNG; 0 = invalid or beyond 65.535 m."""
    mm = np.asarray(depth, dtype=np.float64) * UNIT_MM[unit]
    out = np.zeros(mm.shape, dtype=np.uint16)
    ok = np.isfinite(mm) & (mm > 0) & (mm < 65535.5)
    out[ok] = np.round(mm[ok]).astype(np.uint16)
    return out
