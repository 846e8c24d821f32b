"""COLMAP ``cameras.txt`` (``colmap model_converter --output_type TXT``): one camera per line.

Line: ``CAMERA_ID MODEL WIDTH HEIGHT PARAMS...`` (``#`` comments). Models read (COLMAP's
``src/colmap/sensor/models.h`` parameter order): ``SIMPLE_PINHOLE f cx cy``, ``PINHOLE fx fy cx cy``,
``SIMPLE_RADIAL f cx cy k``, ``RADIAL f cx cy k1 k2``, ``OPENCV fx fy cx cy k1 k2 p1 p2``,
``FULL_OPENCV fx fy cx cy k1 k2 p1 p2 k3 k4 k5 k6`` and ``OPENCV_FISHEYE fx fy cx cy k1 k2 k3 k4``.
COLMAP puts the centre of the top-left pixel at (0.5, 0.5); ``io.colmap_pixels.from_colmap_pixels``
shifts the principal point to OpenCV's (0, 0). Cameras are named by their CAMERA_ID.
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from epipolar.errors import CalibrationError
from epipolar.io.calibration.base import CalibrationFile, build_camera, check_principal_point, floats
from epipolar.io.colmap_pixels import from_colmap_pixels

# model: (parameter count, lens model)
MODELS = {
    "SIMPLE_PINHOLE": (3, "pinhole"),
    "PINHOLE": (4, "pinhole"),
    "SIMPLE_RADIAL": (4, "pinhole"),
    "RADIAL": (5, "pinhole"),
    "OPENCV": (8, "pinhole"),
    "FULL_OPENCV": (12, "pinhole"),
    "OPENCV_FISHEYE": (8, "fisheye"),
}
_LINE = re.compile(r"^\s*(\d+)\s+([A-Z_]+)\s+(\d+)\s+(\d+)\s+(.*)$")


def is_colmap(text: str) -> bool:
    lines = [line for line in text.splitlines() if line.strip() and not line.lstrip().startswith("#")]
    return bool(lines) and all(_LINE.match(line) for line in lines)


def read_colmap(text: str, p: Path) -> CalibrationFile:
    cameras = {}
    for number, line in enumerate(text.splitlines(), 1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        camera_id, model, width, height, rest = _LINE.match(line).groups()
        where = f"line {number} (camera {camera_id})"
        if model not in MODELS:
            raise CalibrationError(
                f"{p}: {where}: COLMAP model {model} is not supported; expected one of {', '.join(MODELS)}"
            )
        count, lens = MODELS[model]
        params = floats(rest, p, f"{where} {model} parameters", count)
        K, dist = _intrinsics(model, params)
        K[:2, 2] = from_colmap_pixels(K[:2, 2])
        if camera_id in cameras:
            raise CalibrationError(f"{p}: {where}: camera id {camera_id} appears twice")
        camera = build_camera(K, dist, (int(width), int(height)), camera_id, lens, p, where)
        check_principal_point(camera, p, where)
        cameras[camera_id] = camera
    return CalibrationFile(p, "colmap", cameras)


def _intrinsics(model: str, params: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    if model.startswith("SIMPLE") or model == "RADIAL":
        f, cx, cy = params[:3]
        fx = fy = f
        extra = params[3:]
        # SIMPLE_RADIAL / RADIAL: radial k (k1, k2) on normalized coordinates, OpenCV's k1, k2.
        dist = np.zeros(5) if extra.size else np.zeros(0)
        dist[: extra.size] = extra
    else:
        fx, fy, cx, cy = params[:4]
        dist = params[4:].copy()
    return np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]]), dist
