"""Kalibr camchain YAML (``kalibr_calibrate_cameras`` output): ``cam0``, ``cam1``, ... and ``T_cn_cnm1``.

Each ``camN`` holds ``camera_model`` (only ``pinhole`` is read), ``intrinsics: [fu, fv, pu, pv]`` (px),
``distortion_model`` (``radtan``: OpenCV pinhole k1 k2 p1 p2; ``equidistant``: OpenCV fisheye k1..k4;
``none``), ``distortion_coeffs`` and ``resolution: [width, height]``. ``T_cn_cnm1`` (4x4) of ``camN``
is the transform from camera N-1 to camera N (``X_N = T X_N-1``, Kalibr's wiki "camchain.yaml"), so
the chain gives every camera's pose relative to ``cam0``.
"""

from __future__ import annotations

import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from epipolar.errors import CalibrationError
from epipolar.io.calibration.base import CalibrationFile, build_camera, check_principal_point, lens_model

_CAM = re.compile(r"^cam(\d+)$")
_KNOWN = {
    "camera_model", "intrinsics", "distortion_model", "distortion_coeffs", "resolution", "T_cn_cnm1",
    "T_cam_imu", "timeshift_cam_imu", "rostopic", "cam_overlaps", "line_delay",
}  # fmt: skip


def is_kalibr(tree: Any) -> bool:
    """A mapping whose keys include ``cam0`` holding ``intrinsics``."""
    return (
        isinstance(tree, Mapping) and isinstance(tree.get("cam0"), Mapping) and "intrinsics" in tree["cam0"]
    )


def read_kalibr(tree: Mapping[str, Any], p: Path) -> CalibrationFile:
    """The cameras of a Kalibr camchain (named ``cam0``, ``cam1``...; aliases ``left``, ``right``)."""
    names = sorted((key for key in map(str, tree) if _CAM.match(key)), key=lambda k: int(k[3:]))
    cameras, poses = {}, {}
    R_chain, T_chain = np.eye(3), np.zeros(3)
    for index, name in enumerate(names):
        if name != f"cam{index}":
            raise CalibrationError(
                f"{p}: cameras must be numbered cam0, cam1, ... without gaps; found {name}"
            )
        entry = tree[name]
        if not isinstance(entry, Mapping):
            raise CalibrationError(f"{p}: {name}: expected a mapping, got {type(entry).__name__}")
        cameras[name] = _camera(entry, p, name)
        if index == 0:
            continue
        if "T_cn_cnm1" not in entry:
            continue  # a camera without extrinsics: usable alone, not in a rig
        T = _array(entry["T_cn_cnm1"], p, f"{name}.T_cn_cnm1", (4, 4))
        R_chain, T_chain = T[:3, :3] @ R_chain, T[:3, :3] @ T_chain + T[:3, 3]
        poses[name] = (R_chain.copy(), T_chain.copy())
    aliases = {"left": "cam0", "right": "cam1"} if len(cameras) >= 2 else {}
    return CalibrationFile(p, "kalibr", cameras, aliases, poses)


def _camera(entry: Mapping[str, Any], p: Path, name: str):
    for key in map(str, entry):
        # Other keys (newer Kalibr versions add some) are ignored, but never one that may hold the
        # lens: its values would otherwise be lost.
        if key not in _KNOWN and any(word in key.lower() for word in ("dist", "intrinsic", "model")):
            raise CalibrationError(
                f"{p}: {name}.{key}: unknown Kalibr key; expected {', '.join(sorted(_KNOWN))}"
            )
    camera_model = entry.get("camera_model", "pinhole")
    if camera_model != "pinhole":
        raise CalibrationError(
            f"{p}: {name}.camera_model: {camera_model!r} is not supported; expected pinhole "
            "(with distortion_model radtan or equidistant)"
        )
    fu, fv, pu, pv = _array(entry.get("intrinsics"), p, f"{name}.intrinsics", (4,))
    K = np.array([[fu, 0.0, pu], [0.0, fv, pv], [0.0, 0.0, 1.0]])
    model_name = entry.get("distortion_model", "none")
    model = lens_model(model_name, p, f"{name}.distortion_model")
    dist = np.zeros(0)
    if model_name != "none":
        dist = _array(entry.get("distortion_coeffs"), p, f"{name}.distortion_coeffs", (4,))
    size = None
    if "resolution" in entry:
        w, h = _array(entry["resolution"], p, f"{name}.resolution", (2,))
        size = (int(w), int(h))
    camera = build_camera(K, dist, size, name, model, p, f"{name}.intrinsics")
    check_principal_point(camera, p, f"{name}.intrinsics")
    return camera


def _array(value: Any, p: Path, key: str, shape: tuple[int, ...]) -> np.ndarray:
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise CalibrationError(f"{p}: {key}: expected numbers of shape {shape}, got {value!r:.60}") from None
    if array.shape != shape:
        raise CalibrationError(f"{p}: {key}: expected shape {shape}, got {array.shape}")
    if not np.isfinite(array).all():
        raise CalibrationError(f"{p}: {key}: expected finite values, found NaN or inf")
    return array
