"""A calibrated stereo rig: two cameras, the pose of camera 2 in camera 1, and its rectification.

Frames (docs/conventions.md): ``R, T`` are OpenCV's ``stereoCalibrate`` outputs, the transform
``cam2_from_cam1`` (``X2 = R @ X1 + T``), T in the unit of the board's square size (metres when
``--square`` is in metres). ``E = [T]x R`` and ``F = K2^-T E K1^-1`` so that ``x2^T F x1 = 0``.
Rectification is OpenCV's ``stereoRectify`` with CALIB_ZERO_DISPARITY and ``alpha = 0`` (only valid
pixels), or ``cv2.fisheye.stereoRectify`` with ``balance = 0`` for a fisheye rig: ``R1, R2`` rotate
each camera into the common rectified frame, ``P1, P2`` (3x4) project into the rectified images,
``Q`` (4x4) maps ``(x, y, d, 1)`` to 3D. Both cameras of a rig have the same lens model.

Files are OpenCV FileStorage YAML with the keys of OpenCV's ``stereo_calib.cpp`` sample
(``K1 D1 K2 D2 R T E F R1 R2 P1 P2 Q``) plus ``image_width``, ``image_height``, ``distortion_model``
(``pinhole`` / ``fisheye``), ``rms``, ``per_view_errors`` (views x 2, left / right RMS px) and the
standard errors of the intrinsics (``std_intrinsics1`` / ``2``, when calibrated here), so that
``cv2.FileStorage(path, cv2.FILE_STORAGE_READ)`` reads them back. :func:`load_rig` also reads the
rigs of Kalibr camchains and KITTI calibration files (``epipolar.io.calibration``).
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
        if self.camera1.model != self.camera2.model:
            raise CalibrationError(
                f"rig: camera 1 is {self.camera1.model} and camera 2 {self.camera2.model}; a rig's cameras "
                "must share one lens model"
            )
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
            cached = _stereo_rectify(self.camera1, self.camera2, self.image_size, self.R, self.T)
            self.info["_rectification"] = cached
        return cached

    @property
    def model(self) -> str:
        """Lens model of both cameras, ``"pinhole"`` or ``"fisheye"``."""
        return self.camera1.model

    def rectified_points(self, pts: np.ndarray, side: int) -> np.ndarray:
        """(N, 2) pixels of camera ``side`` (1 or 2) in its rectified image: undistorted with the lens
        model, rotated by R1 / R2 and projected by P1 / P2 (what the rectification maps do to pixels)."""
        rect = self.rectification()
        camera, R, P = (
            (self.camera1, rect["R1"], rect["P1"]) if side == 1 else (self.camera2, rect["R2"], rect["P2"])
        )
        rays = np.column_stack([camera.normalize(pts), np.ones(len(pts))]) @ R.T
        projected = rays @ P[:, :3].T
        return projected[:, :2] / projected[:, 2:3]

    def scaled(self, width: int, height: int) -> StereoRig:
        """The rig for images resized to ``width x height`` (K scaled, R and T unchanged)."""
        w, h = self.image_size
        sx, sy = width / w, height / h
        info = {k: v for k, v in self.info.items() if not k.startswith("_")}
        return replace(
            self, camera1=self.camera1.scaled(sx, sy), camera2=self.camera2.scaled(sx, sy), info=info
        )


def _stereo_rectify(camera1: Camera, camera2: Camera, size, R: np.ndarray, T: np.ndarray) -> dict:
    if camera1.model == "fisheye":
        # balance 0: the rectified images hold only valid pixels, like alpha = 0 below.
        R1, R2, P1, P2, Q = cv2.fisheye.stereoRectify(
            camera1.K, camera1.dist.reshape(4, 1), camera2.K, camera2.dist.reshape(4, 1), size, R,
            T.reshape(3, 1), flags=cv2.CALIB_ZERO_DISPARITY, balance=0.0, fov_scale=1.0,
        )  # fmt: skip
    else:
        R1, R2, P1, P2, Q, _, _ = cv2.stereoRectify(
            camera1.K, camera1.dist.reshape(1, -1), camera2.K, camera2.dist.reshape(1, -1), size, R,
            T.reshape(3, 1), flags=cv2.CALIB_ZERO_DISPARITY, alpha=0,
        )  # fmt: skip
    return {"R1": R1, "R2": R2, "P1": P1, "P2": P2, "Q": Q}


def save_rig(rig: StereoRig, path: str | os.PathLike[str]) -> Path:
    """Write the rig as OpenCV FileStorage YAML (keys in the module docstring). Returns the path."""
    from epipolar.io.calibration import write_value

    p = Path(path)
    rect = rig.rectification()
    storage = cv2.FileStorage(
        "", cv2.FILE_STORAGE_WRITE | cv2.FILE_STORAGE_MEMORY | cv2.FILE_STORAGE_FORMAT_YAML
    )
    storage.write("image_width", int(rig.image_size[0]))
    storage.write("image_height", int(rig.image_size[1]))
    storage.write("distortion_model", rig.model)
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
    for key, value in calibration_extras(rig.info).items():
        write_value(storage, key, value)
    p.write_text(storage.releaseAndGetString(), encoding="utf-8")
    return p


def calibration_extras(info: dict) -> dict:
    """What a calibration adds to its file besides the cameras: view names, standard errors of the
    intrinsics ({name: value}, from the single-camera fits), rejected views and warnings."""
    extras: dict = {}
    if info.get("per_view_rms"):
        extras["view_names"] = list(info["per_view_rms"])
    for side in (1, 2):
        if info.get(f"std_intrinsics{side}"):
            extras[f"std_intrinsics{side}"] = info[f"std_intrinsics{side}"]
    if info.get("rejected"):
        extras["rejected_views"] = [f"{name}: {why}" for name, why in info["rejected"].items()]
    if info.get("warnings"):
        extras["warnings"] = list(info["warnings"])
    return extras


def load_rig(path: str | os.PathLike[str]) -> StereoRig:
    """Read a rig: :func:`save_rig` / OpenCV stereo files (K1 D1 K2 D2 R T + size), Kalibr camchains
    (cam0, cam1) and KITTI files (P0, P1 / 00, 01 ...); ``path#a,b`` picks two cameras of a file with
    more (``calib.txt#P2,P3``: KITTI's colour pair)."""
    from epipolar.io.calibration import read_calibration, split_selector

    p, selector = split_selector(path)
    calib = read_calibration(p)
    if selector is not None:
        names = [part.strip() for part in selector.split(",")]
        if len(names) != 2:
            raise CalibrationError(f"{p}: '#{selector}': expected two camera names 'first,second'")
        first, second = (calib.resolve(name) for name in names)
    else:
        first = calib.names[0]
        second = next((name for name in calib.names[1:] if name in calib.poses), None)
    if second is None or second not in calib.poses or (first not in calib.poses and first != calib.names[0]):
        what = "3x3 'R' and 3x1 'T' besides K1 K2" if calib.format == "opencv" else "camera poses"
        raise CalibrationError(f"{p}: not a stereo rig (expected {what})")
    identity = (np.eye(3), np.zeros(3))
    R_a, T_a = calib.poses.get(first, identity)
    R_b, T_b = calib.poses[second]
    R = R_b @ R_a.T  # cam_second_from_cam_first of two poses relative to one reference camera
    T = T_b - R @ T_a
    camera1, camera2 = calib.cameras[first], calib.cameras[second]
    if camera1.image_size is None:
        raise CalibrationError(f"{p}: no image size (expected image_width and image_height)")
    if camera2.image_size is None:
        camera2 = replace(camera2, image_size=camera1.image_size)
    return StereoRig(camera1, camera2, R, T, calib.rms)


def ros_camera_info(
    camera: Camera, name: str, R: np.ndarray | None = None, P: np.ndarray | None = None
) -> dict:
    """A ROS ``sensor_msgs/CameraInfo`` YAML document of ``camera`` (rectification ``R`` 3x3 and
    projection ``P`` 3x4 default to the identity and ``[K | 0]``)."""
    if camera.image_size is None:
        raise CalibrationError(f"{name}: image size unknown, ROS camera_info needs it")
    dist = [float(v) for v in camera.dist] or [0.0] * 5
    model = "plumb_bob" if len(dist) <= 5 else "rational_polynomial"
    if camera.model == "fisheye":
        model = "equidistant"  # image_pipeline's name for OpenCV's fisheye model
    R = np.eye(3) if R is None else np.asarray(R, dtype=np.float64)
    P = np.hstack([camera.K, np.zeros((3, 1))]) if P is None else np.asarray(P, dtype=np.float64)
    return {
        "image_width": int(camera.image_size[0]),
        "image_height": int(camera.image_size[1]),
        "camera_name": name,
        "camera_matrix": {"rows": 3, "cols": 3, "data": [float(v) for v in camera.K.ravel()]},
        "distortion_model": model,
        "distortion_coefficients": {"rows": 1, "cols": len(dist), "data": dist},
        "rectification_matrix": {"rows": 3, "cols": 3, "data": [float(v) for v in R.ravel()]},
        "projection_matrix": {"rows": 3, "cols": 4, "data": [float(v) for v in P.ravel()]},
    }


def write_ros_camera_info(document: dict, path: str | os.PathLike[str]) -> Path:
    """Write a document of :func:`ros_camera_info` as YAML. Returns the path."""
    p = Path(path)
    p.write_text(yaml.safe_dump(document, sort_keys=False), encoding="utf-8")
    return p
