"""Lens models: OpenCV's pinhole distortion and OpenCV's fisheye (equidistant Kannala-Brandt) model.

Both act on normalized coordinates ``x_n = (X / Z, Y / Z)`` of the camera frame (docs/conventions.md);
the camera matrix ``K`` is applied afterwards by :class:`epipolar.camera.Camera`.

- ``"pinhole"``: OpenCV's radial-tangential model ``(k1, k2, p1, p2[, k3[, k4, k5, k6[, s1..s4[, tx,
  ty]]]])`` (``cv2.undistortPoints`` / ``cv2.projectPoints``); 0, 4, 5, 8, 12 or 14 coefficients.
- ``"fisheye"``: ``theta_d = theta (1 + k1 theta^2 + k2 theta^4 + k3 theta^6 + k4 theta^8)`` with
  ``theta`` the angle of the ray to the optical axis (Kannala & Brandt 2006; OpenCV's ``cv2.fisheye``
  module, ROS / Kalibr "equidistant", COLMAP ``OPENCV_FISHEYE``); exactly 4 coefficients. All-zero
  coefficients are still the equidistant projection ``r = theta``, not a pinhole.
"""

from __future__ import annotations

import re
from typing import Any

import cv2
import numpy as np

from epipolar.errors import BackendError, CalibrationError

#: Names of the lens models, and the distortion vector lengths each accepts.
MODELS = ("pinhole", "fisheye")
DIST_LENGTHS = {"pinhole": (0, 4, 5, 8, 12, 14), "fisheye": (4,)}

# undistortPoints runs 5 fixed iterations by default, which leaves errors of 0.1 px and more near the
# corners of strongly distorted lenses (OpenCV 5.1 docs, note on undistortPoints). Iterate to
# convergence instead; EPS is measured in the units of the camera matrix passed, here normalized.
_CRITERIA = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 100, 1e-14)
_IDENTITY = np.eye(3)


def check_model(model: Any, name: str = "model") -> str:
    """The model name, or CalibrationError naming ``name`` when it is not one of :data:`MODELS`."""
    if not isinstance(model, str) or model not in MODELS:
        raise CalibrationError(f"{name}: expected one of {', '.join(MODELS)}, got {model!r}")
    return model


def check_length(dist: np.ndarray, model: str, name: str = "dist") -> None:
    """Refuse a distortion vector whose length the model does not have."""
    lengths = DIST_LENGTHS[model]
    if dist.size not in lengths:
        expected = ", ".join(map(str, lengths))
        what = "fisheye k1..k4" if model == "fisheye" else "OpenCV distortion"
        raise CalibrationError(f"{name}: expected {expected} {what} coefficients, got {dist.size}")


def is_identity(dist: np.ndarray, model: str) -> bool:
    """True when pixels need no undistortion: a pinhole camera with all-zero coefficients."""
    return model == "pinhole" and not np.any(dist != 0)


def undistort_normalized(xy: np.ndarray, dist: np.ndarray, model: str) -> np.ndarray:
    """Distorted normalized points (N, 2) to undistorted ones (N, 2), iterated to convergence.

    Fisheye points at or beyond 90 degrees from the axis have no ``(X / Z, Y / Z)``: OpenCV returns
    non-finite or meaningless values there, as it does for any point outside the lens' field of view.
    """
    if len(xy) == 0 or is_identity(dist, model):
        return np.asarray(xy, dtype=np.float64).copy()
    points = np.ascontiguousarray(xy, dtype=np.float64).reshape(-1, 1, 2)
    try:
        if model == "fisheye":
            out = cv2.fisheye.undistortPoints(points, _IDENTITY, dist.reshape(4, 1), criteria=_CRITERIA)
        else:
            out = cv2.undistortPoints(points, _IDENTITY, dist, criteria=_CRITERIA)
    except cv2.error as exc:
        call = "cv2.fisheye.undistortPoints" if model == "fisheye" else "cv2.undistortPoints"
        raise BackendError(f"{call} failed on {len(xy)} points: {cv_reason(exc)}") from None
    return out.reshape(-1, 2).astype(np.float64)


def distort_normalized(xy: np.ndarray, dist: np.ndarray, model: str) -> np.ndarray:
    """Undistorted normalized points (N, 2) to distorted normalized points (N, 2) (the forward model)."""
    if len(xy) == 0 or is_identity(dist, model):
        return np.asarray(xy, dtype=np.float64).copy()
    obj = np.column_stack([xy, np.ones(len(xy))]).reshape(-1, 1, 3)
    try:
        if model == "fisheye":
            out, _ = cv2.fisheye.projectPoints(obj, np.zeros(3), np.zeros(3), _IDENTITY, dist.reshape(4, 1))
        else:
            out, _ = cv2.projectPoints(obj, np.zeros(3), np.zeros(3), _IDENTITY, dist)
    except cv2.error as exc:
        call = "cv2.fisheye.projectPoints" if model == "fisheye" else "cv2.projectPoints"
        raise BackendError(f"{call} failed on {len(xy)} points: {cv_reason(exc)}") from None
    return out.reshape(-1, 2).astype(np.float64)


def undistort_rectify_map(
    K: np.ndarray,
    dist: np.ndarray,
    model: str,
    R: np.ndarray,
    P: np.ndarray,
    size: tuple[int, int],
) -> tuple[np.ndarray, np.ndarray]:
    """``cv2.remap`` maps (CV_16SC2) from the image of (K, dist, model) to the camera ``P`` rotated by R.

    ``R`` (3, 3) rotates the camera frame into the new one, ``P`` (3, 3) or (3, 4) projects into the
    new image of ``size`` (width, height) px.
    """
    if model == "fisheye":
        return cv2.fisheye.initUndistortRectifyMap(K, dist.reshape(4, 1), R, P, size, cv2.CV_16SC2)
    return cv2.initUndistortRectifyMap(K, dist, R, P, size, cv2.CV_16SC2)


def undistort_image(image: np.ndarray, K: np.ndarray, dist: np.ndarray, model: str) -> np.ndarray:
    """The image as the pinhole camera ``K`` without distortion would see it (same size, bilinear)."""
    if is_identity(dist, model):
        return image.copy()
    height, width = image.shape[:2]
    map1, map2 = undistort_rectify_map(K, dist, model, np.eye(3), K, (width, height))
    return cv2.remap(image, map1, map2, cv2.INTER_LINEAR)


def cv_reason(exc: BaseException) -> str:
    """One line from a cv2.error: the message without OpenCV's source path prefix."""
    text = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
    match = re.search(r"error: \(-?\d+:[^)]*\) (.*)$", text)
    return match.group(1) if match else text
