"""What every calibration reader returns: the cameras of one file, by name, and their relative poses."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from epipolar.camera import Camera
from epipolar.errors import CalibrationError

# Distortion model names used by ROS (camera_info), Kalibr, OpenCV samples and our own files, and the
# lens model of epipolar.lens each one is.
MODEL_NAMES = {
    "pinhole": "pinhole",
    "plumb_bob": "pinhole",
    "rational_polynomial": "pinhole",
    "radtan": "pinhole",
    "radial-tangential": "pinhole",
    "opencv": "pinhole",
    "none": "pinhole",
    "fisheye": "fisheye",
    "equidistant": "fisheye",
    "equi": "fisheye",
    "kannala_brandt": "fisheye",
    "kannala-brandt": "fisheye",
}


@dataclass(frozen=True)
class CalibrationFile:
    """The cameras of one calibration file.

    Attributes:
        path: the file.
        format: ``"opencv"``, ``"ros"``, ``"json"``, ``"kalibr"``, ``"kitti-odometry"``, ``"kitti-raw"``,
            ``"colmap"`` or ``"middlebury"``.
        cameras: {name: Camera} in file order (``left``/``right``, ``cam0``, ``P2``, COLMAP ids ...).
        aliases: other names a camera answers to (``{"left": "cam0", "right": "cam1"}``).
        poses: {name: (R (3, 3), T (3,))}, the camera's pose ``cam_from_first`` relative to the first
            camera (``X_cam = R X_first + T``), for the cameras whose file gives it.
        rms: the calibration's reprojection RMS (px) when the file records it.
    """

    path: Path
    format: str
    cameras: dict[str, Camera]
    aliases: dict[str, str] = field(default_factory=dict)
    poses: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    rms: float | None = None

    @property
    def names(self) -> list[str]:
        return list(self.cameras)

    def resolve(self, which: str | None) -> str:
        """The name of camera ``which`` (a name or an alias); None is the first camera."""
        if which is None:
            return self.names[0]
        name = self.aliases.get(which, which)
        if name not in self.cameras:
            listed = ", ".join(self.names + [a for a in self.aliases if a not in self.cameras])
            kind = "mono" if len(self.cameras) == 1 else f"{len(self.cameras)}-camera"
            raise CalibrationError(
                f"{self.path}: no camera {which!r} in this {kind} {self.format} file; it has: {listed}"
            )
        return name

    def camera(self, which: str | None = None) -> Camera:
        return self.cameras[self.resolve(which)]


def lens_model(value: Any, p: Path, key: str) -> str:
    """``epipolar.lens`` model of a distortion model name (case-insensitive), or a one-line error."""
    if isinstance(value, str) and value.strip().lower() in MODEL_NAMES:
        return MODEL_NAMES[value.strip().lower()]
    raise CalibrationError(
        f"{p}: key '{key}': unsupported distortion model {value!r}; expected plumb_bob, "
        "rational_polynomial, radtan (OpenCV pinhole) or equidistant / fisheye (OpenCV fisheye)"
    )


def build_camera(K: Any, dist: Any, size: Any, name: str, model: str, p: Path, key: str) -> Camera:
    """Camera(...) whose validation errors name the file and ``key`` instead of Camera's arguments."""
    try:
        return Camera(K, dist, size, name, model)
    except CalibrationError as exc:
        label, _, reason = str(exc).partition(": ")
        raise CalibrationError(f"{p}: {key}: {reason or exc}") from None


def check_principal_point(camera: Camera, p: Path, key: str) -> None:
    if camera.image_size is None:
        return
    w, h = camera.image_size
    # Pixel centres at integers: the image spans [-0.5, w - 0.5]; allow the edges themselves.
    if not (-0.5 <= camera.cx <= w - 0.5 and -0.5 <= camera.cy <= h - 0.5):
        raise CalibrationError(
            f"{p}: key '{key}': principal point ({camera.cx:g}, {camera.cy:g}) lies outside the {w}x{h} image"
        )


def floats(text: str, p: Path, what: str, count: int | tuple[int, ...] | None = None) -> np.ndarray:
    """Whitespace-separated numbers of a text line, float64, with a one-line error naming ``what``."""
    try:
        values = np.array([float(v) for v in text.replace(",", " ").split()], dtype=np.float64)
    except ValueError:
        raise CalibrationError(f"{p}: {what}: expected numbers, got {text.strip()[:60]!r}") from None
    counts = (count,) if isinstance(count, int) else count
    if counts is not None and values.size not in counts:
        expected = " or ".join(map(str, counts))
        raise CalibrationError(f"{p}: {what}: expected {expected} numbers, got {values.size}")
    if not np.isfinite(values).all():
        raise CalibrationError(f"{p}: {what}: expected finite numbers, found NaN or inf")
    return values
