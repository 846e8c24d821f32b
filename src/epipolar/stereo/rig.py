"""A calibrated stereo rig: two cameras, the pose of camera 2 in camera 1, and its rectification.

Frames (docs/conventions.md): ``R, T`` are OpenCV's ``stereoCalibrate`` outputs, the transform
``cam2_from_cam1`` (``X2 = R @ X1 + T``), T in the unit of the board's square size (metres when
``--square`` is in metres). ``E = [T]x R`` and ``F = K2^-T E K1^-1`` so that ``x2^T F x1 = 0``.
Rectification is OpenCV's ``stereoRectify`` with CALIB_ZERO_DISPARITY and ``alpha = 0`` (only valid
pixels): ``R1, R2`` rotate each camera into the common rectified frame, ``P1, P2`` (3x4) project into the
rectified images, ``Q`` (4x4) maps ``(x, y, d, 1)`` to 3D.

Files are OpenCV FileStorage YAML with the keys of OpenCV's ``stereo_calib.cpp`` sample
(``K1 D1 K2 D2 R T E F R1 R2 P1 P2 Q``) plus ``image_width``, ``image_height``, ``rms`` and
``per_view_errors`` (views x 2, left / right RMS px, when calibrated here), so that
``cv2.FileStorage(path, cv2.FILE_STORAGE_READ)`` reads them back.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field, replace
from pathlib import Path

import cv2
import numpy as np
import yaml

from epipolar.camera import Camera
from epipolar.errors import CalibrationError
from epipolar.geometry import skew
from epipolar.io import atomic


@dataclass(frozen=True, eq=False)
class StereoRig:
    """Two calibrated cameras with known relative pose.

    Attributes:
        camera1, camera2: left / right cameras (K px, OpenCV distortion, image size (w, h)).
        R: (3, 3) rotation cam2_from_cam1.
        T: (3,) translation cam2_from_cam1, in the unit of the calibration board.
        rms: stereo reprojection RMS in px, None when unknown.
        info: free statistics from calibration (per-view errors, rejected views, ...).
    """

    camera1: Camera
    camera2: Camera
    R: np.ndarray
    T: np.ndarray
    rms: float | None = None
    info: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        R = np.asarray(self.R, dtype=np.float64).reshape(3, 3)
        T = np.asarray(self.T, dtype=np.float64).reshape(3)
        if not (np.isfinite(R).all() and np.isfinite(T).all()):
            raise CalibrationError("rig: R and T must be finite")
        if abs(np.linalg.det(R) - 1) > 1e-3 or np.abs(R @ R.T - np.eye(3)).max() > 1e-3:
            raise CalibrationError("rig: R is not a rotation matrix")
        if self.camera1.image_size is None:
            raise CalibrationError("rig: the image size of camera 1 is unknown")
        object.__setattr__(self, "R", R)
        object.__setattr__(self, "T", T)

    @property
    def image_size(self) -> tuple[int, int]:
        """(width, height) px of the images the rig was calibrated on."""
        return self.camera1.image_size

    @property
    def baseline(self) -> float:
        """|T|, in the calibration's unit."""
        return float(np.linalg.norm(self.T))

    @property
    def E(self) -> np.ndarray:
        """(3, 3) essential matrix ``[T]x R`` (x2n^T E x1n = 0 on normalized coordinates)."""
        return skew(self.T) @ self.R

    @property
    def F(self) -> np.ndarray:
        """(3, 3) fundamental matrix ``K2^-T E K1^-1`` with ``x2^T F x1 = 0``, scaled to ``F[2, 2] = 1``
        when possible."""
        F = np.linalg.inv(self.camera2.K).T @ self.E @ np.linalg.inv(self.camera1.K)
        return F / F[2, 2] if abs(F[2, 2]) > 1e-12 else F / np.linalg.norm(F)

    def rectification(self) -> dict[str, np.ndarray]:
        """OpenCV's ``stereoRectify`` at the rig's resolution: R1, R2 (3x3), P1, P2 (3x4), Q (4x4)."""
        cached = self.info.get("_rectification")
        if cached is None:
            R1, R2, P1, P2, Q, _, _ = cv2.stereoRectify(
                self.camera1.K,
                self.camera1.dist.reshape(1, -1),
                self.camera2.K,
                self.camera2.dist.reshape(1, -1),
                self.image_size,
                self.R,
                self.T.reshape(3, 1),
                flags=cv2.CALIB_ZERO_DISPARITY,
                alpha=0,
            )
            cached = {"R1": R1, "R2": R2, "P1": P1, "P2": P2, "Q": Q}
            self.info["_rectification"] = cached
        return cached

    def scaled(self, width: int, height: int) -> StereoRig:
        """The rig for images resized to ``width x height`` (K scaled, R and T unchanged)."""
        w, h = self.image_size
        sx, sy = width / w, height / h
        info = {k: v for k, v in self.info.items() if not k.startswith("_")}
        return replace(
            self, camera1=self.camera1.scaled(sx, sy), camera2=self.camera2.scaled(sx, sy), info=info
        )


def save_rig(rig: StereoRig, path: str | os.PathLike[str]) -> Path:
    """Write the rig as OpenCV FileStorage YAML (keys in the module docstring). Returns the path."""
    p = Path(path)
    rect = rig.rectification()
    storage = cv2.FileStorage(
        "", cv2.FILE_STORAGE_WRITE | cv2.FILE_STORAGE_MEMORY | cv2.FILE_STORAGE_FORMAT_YAML
    )
    storage.write("image_width", int(rig.image_size[0]))
    storage.write("image_height", int(rig.image_size[1]))
    for key, value in (
        ("K1", rig.camera1.K),
        ("D1", rig.camera1.dist.reshape(1, -1)),
        ("K2", rig.camera2.K),
        ("D2", rig.camera2.dist.reshape(1, -1)),
        ("R", rig.R),
        ("T", rig.T.reshape(3, 1)),
        ("E", rig.E),
        ("F", rig.F),
        *rect.items(),
    ):
        storage.write(key, np.ascontiguousarray(value, dtype=np.float64))
    if rig.rms is not None:
        storage.write("rms", float(rig.rms))
    per_view = rig.info.get("per_view_rms")
    if per_view:  # (views, 2) left / right RMS px, in the order of the kept views
        storage.write("per_view_errors", np.array(list(per_view.values()), dtype=np.float64).reshape(-1, 2))
    return atomic.write_text(p, storage.releaseAndGetString())


def load_rig(path: str | os.PathLike[str]) -> StereoRig:
    """Read a rig written by :func:`save_rig` or OpenCV's stereo samples (K1 D1 K2 D2 R T + size)."""
    from epipolar.io.calibration import load_camera

    p = Path(path)
    camera1 = load_camera(p, "left")
    camera2 = load_camera(p, "right")
    try:
        storage = cv2.FileStorage(str(p), cv2.FILE_STORAGE_READ)  # kept in a variable (OpenCV 5 quirk)
        nodes = {key: storage.getNode(key) for key in ("R", "T", "rms")}
        R = nodes["R"].mat() if not nodes["R"].empty() else None
        T = nodes["T"].mat() if not nodes["T"].empty() else None
        rms = nodes["rms"].real() if not nodes["rms"].empty() else None
        storage.release()
    except cv2.error as exc:
        raise CalibrationError(f"{p}: OpenCV cannot read it as FileStorage: {exc.err}") from None
    if R is None or T is None or np.size(R) != 9 or np.size(T) != 3:
        raise CalibrationError(f"{p}: not a stereo rig (expected 3x3 'R' and 3x1 'T' besides K1 K2)")
    if camera1.image_size is None:
        raise CalibrationError(f"{p}: no image size (expected image_width and image_height)")
    if camera2.image_size is None:
        camera2 = replace(camera2, image_size=camera1.image_size)
    return StereoRig(camera1, camera2, R, T, rms)


def ros_camera_info(
    camera: Camera, name: str, R: np.ndarray | None = None, P: np.ndarray | None = None
) -> dict:
    """A ROS ``sensor_msgs/CameraInfo`` YAML document of ``camera`` (rectification ``R`` 3x3 and
    projection ``P`` 3x4 default to the identity and ``[K | 0]``)."""
    if camera.image_size is None:
        raise CalibrationError(f"{name}: image size unknown, ROS camera_info needs it")
    dist = [float(v) for v in camera.dist] or [0.0] * 5
    R = np.eye(3) if R is None else np.asarray(R, dtype=np.float64)
    P = np.hstack([camera.K, np.zeros((3, 1))]) if P is None else np.asarray(P, dtype=np.float64)
    return {
        "image_width": int(camera.image_size[0]),
        "image_height": int(camera.image_size[1]),
        "camera_name": name,
        "camera_matrix": {"rows": 3, "cols": 3, "data": [float(v) for v in camera.K.ravel()]},
        "distortion_model": "plumb_bob" if len(dist) <= 5 else "rational_polynomial",
        "distortion_coefficients": {"rows": 1, "cols": len(dist), "data": dist},
        "rectification_matrix": {"rows": 3, "cols": 3, "data": [float(v) for v in R.ravel()]},
        "projection_matrix": {"rows": 3, "cols": 4, "data": [float(v) for v in P.ravel()]},
    }


def write_ros_camera_info(document: dict, path: str | os.PathLike[str]) -> Path:
    """Write a document of :func:`ros_camera_info` as YAML. Returns the path."""
    return atomic.write_text(path, yaml.safe_dump(document, sort_keys=False))
