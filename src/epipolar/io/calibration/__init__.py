"""Read and write camera calibration files.

Formats read by :func:`read_calibration` / :func:`load_camera`, detected from the content (the table
in docs/cli.md lists them with their keys and lens models):

- OpenCV FileStorage YAML / XML / JSON, ROS ``camera_info`` (files and ``rostopic`` / ``ros2 topic
  echo`` dumps) and plain JSON: :mod:`epipolar.io.calibration.opencv`;
- Kalibr camchains: :mod:`~epipolar.io.calibration.kalibr`; KITTI odometry and raw:
  :mod:`~epipolar.io.calibration.kitti`; COLMAP ``cameras.txt``: :mod:`~epipolar.io.calibration.colmap`;
  Middlebury ``calib.txt``: :mod:`epipolar.io.middlebury`.

Any of them may be gzip-compressed and UTF-8 or UTF-16 encoded. A file with several cameras is read
whole; ``path#name`` (or ``which``) picks one camera by the name the file gives it.

Every problem raises a one-line :class:`CalibrationError` naming the file and the key; OpenCV
parsing errors never escape as ``cv2.error``.
"""

from __future__ import annotations

import json
import os
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from epipolar.camera import Camera
from epipolar.errors import CalibrationError, InputError
from epipolar.io.calibration.base import CalibrationFile
from epipolar.io.calibration.colmap import is_colmap, read_colmap
from epipolar.io.calibration.kalibr import is_kalibr, read_kalibr
from epipolar.io.calibration.kitti import is_kitti_odometry, is_kitti_raw, read_kitti_odometry, read_kitti_raw
from epipolar.io.calibration.opencv import WANTED, read_keyed
from epipolar.io.calibration.source import read_text, split_selector
from epipolar.io.calibration.tree import cv_reason, parse_tree

__all__ = [
    "CalibrationFile",
    "load_camera",
    "read_calibration",
    "save_camera",
    "save_camera_json",
    "split_selector",
    "write_value",
]


def read_calibration(path: str | os.PathLike[str]) -> CalibrationFile:
    """Every camera of a calibration file (a ``#name`` suffix of ``path`` is ignored here).

    Returns
    -------
    CalibrationFile
        ``cameras`` {name: Camera} in file order (K (3, 3) px, dist, lens model, image size (w, h)
        when the file gives it), ``aliases``, ``poses`` {name: (R, T) cam_from_first camera}, ``rms``.
    """
    p, _ = split_selector(path)
    text = read_text(p)
    if text.lstrip()[:1] not in ("%", "<", "{"):  # not FileStorage YAML / XML, not JSON
        text_reader = _text_format(text)
        if text_reader is not None:
            return text_reader(text, p)
    tree = parse_tree(p, text, WANTED)
    if is_kalibr(tree):
        return read_kalibr(tree, p)
    if not isinstance(tree, Mapping):
        raise CalibrationError(
            f"{p}: unknown calibration format: expected an OpenCV FileStorage YAML/XML, ROS camera_info, "
            f"Kalibr, JSON, KITTI, COLMAP cameras.txt or Middlebury calib.txt, got a {type(tree).__name__}"
        )
    kind = "json" if text.lstrip().startswith("{") else "opencv" if "!!opencv" in text else "yaml"
    return read_keyed(tree, p, kind)


def load_camera(path: str | os.PathLike[str], which: str | None = None) -> Camera:
    """Load one camera (K, distortion, lens model, image size, name) from a calibration file.

    Parameters
    ----------
    path : str or PathLike
        Any file :func:`read_calibration` reads; ``"file#name"`` selects a camera of a multi-camera file.
    which : str, optional
        The camera's name in the file (``left`` / ``right`` for OpenCV stereo files, ``cam0`` ..
        for Kalibr, ``P0`` .. ``P3`` for KITTI odometry, ``00`` / ``rect_02`` for KITTI raw, the
        camera id for COLMAP, ``cam0`` / ``cam1`` for Middlebury); default: the ``#name`` of the
        path, else the file's first camera.

    Raises
    ------
    CalibrationError
        Missing or unreadable file, unknown format, missing camera matrix (the message lists the keys
        found), wrong matrix shape, non-finite values, non-positive focal length, unknown or
        ambiguous distortion, principal point outside the image, no camera of that name.
    """
    p, selector = split_selector(path)
    if which is not None and not isinstance(which, str):
        raise CalibrationError(f"which: expected a camera name, got {type(which).__name__}")
    if which is not None and selector is not None and which != selector:
        raise CalibrationError(f"{p}: camera named twice: '#{selector}' in the path and which={which!r}")
    return read_calibration(p).camera(which or selector)


def _text_format(text: str):
    """The reader of a line-based text format (Middlebury, KITTI, COLMAP), or None."""
    if re.search(r"^\s*cam0\s*=\s*\[", text, re.MULTILINE):
        return lambda _text, p: _middlebury(p)
    if is_kitti_raw(text):
        return read_kitti_raw
    if is_kitti_odometry(text):
        return read_kitti_odometry
    if is_colmap(text):
        return read_colmap
    return None


def _middlebury(p: Path) -> CalibrationFile:
    from epipolar.io.middlebury import read_middlebury_calib

    calib = read_middlebury_calib(p)
    # The right camera sits `baseline` mm along +x of the left one: X_1 = X_0 - (baseline, 0, 0).
    poses = {"cam0": (np.eye(3), np.zeros(3)), "cam1": (np.eye(3), np.array([-calib.baseline, 0.0, 0.0]))}
    cameras = {"cam0": calib.camera0, "cam1": calib.camera1}
    return CalibrationFile(p, "middlebury", cameras, {"left": "cam0", "right": "cam1"}, poses)


# ------------------------------------------------------------------------------------------ writing
def save_camera(camera: Camera, path: str | os.PathLike[str], extra: Mapping[str, Any] | None = None) -> Path:
    """Write a camera as an OpenCV FileStorage file that ``cv2.FileStorage`` and :func:`load_camera` read.

    Keys: ``camera_matrix`` (3x3 opencv-matrix, px), ``distortion_model`` (``pinhole`` or
    ``fisheye``), ``distortion_coefficients`` (k x 1), and when known ``image_width`` /
    ``image_height`` (px) and ``camera_name``. YAML, or XML when the path ends in ``.xml``.
    ``extra``: more keys (a calibration's ``rms``, ``per_view_errors``, ``std_intrinsics``, ``warnings``
    ...), written by :func:`write_value`.

    Returns
    -------
    Path
        The path written.
    """
    if not isinstance(camera, Camera):
        raise InputError(f"camera: expected a Camera, got {type(camera).__name__}")
    if not isinstance(path, (str, os.PathLike)):
        raise InputError(f"path: expected a file path, got {type(path).__name__}")
    p = Path(path)
    fmt = cv2.FILE_STORAGE_FORMAT_XML if p.suffix.lower() == ".xml" else cv2.FILE_STORAGE_FORMAT_YAML
    try:
        storage = cv2.FileStorage("", cv2.FILE_STORAGE_WRITE | cv2.FILE_STORAGE_MEMORY | fmt)
        storage.write("camera_matrix", np.ascontiguousarray(camera.K))
        storage.write("distortion_model", camera.model)
        storage.write("distortion_coefficients", np.ascontiguousarray(camera.dist.reshape(-1, 1)))
        if camera.image_size is not None:
            storage.write("image_width", int(camera.image_size[0]))
            storage.write("image_height", int(camera.image_size[1]))
        if camera.name:
            storage.write("camera_name", camera.name)
        for key, value in (extra or {}).items():
            write_value(storage, key, value)
        text = storage.releaseAndGetString()
    except Exception as exc:
        raise CalibrationError(f"{p}: OpenCV could not serialize the camera: {cv_reason(exc)}") from None
    _write_text(p, text)
    return p


def write_value(storage: Any, key: str, value: Any) -> None:
    """Write a number, a string, an array, a list of strings (sequence) or a {name: number} mapping."""
    if isinstance(value, Mapping):
        storage.startWriteStruct(key, cv2.FILE_NODE_MAP)
        for name, number in value.items():
            storage.write(str(name), float(number))
        storage.endWriteStruct()
    elif isinstance(value, (list, tuple)) and all(isinstance(v, str) for v in value):
        storage.startWriteStruct(key, cv2.FILE_NODE_SEQ)
        for item in value:
            storage.write("", item)
        storage.endWriteStruct()
    elif isinstance(value, str):
        storage.write(key, value)
    elif isinstance(value, (int, float, np.integer, np.floating)):
        storage.write(key, float(value))
    else:
        storage.write(key, np.ascontiguousarray(value, dtype=np.float64))


def save_camera_json(camera: Camera, path: str | os.PathLike[str]) -> Path:
    """Write :meth:`Camera.to_dict` as JSON (``K`` 3x3 px, ``dist``, ``model``, ``image_size`` [w, h],
    ``name``)."""
    if not isinstance(camera, Camera):
        raise InputError(f"camera: expected a Camera, got {type(camera).__name__}")
    if not isinstance(path, (str, os.PathLike)):
        raise InputError(f"path: expected a file path, got {type(path).__name__}")
    p = Path(path)
    _write_text(p, json.dumps(camera.to_dict(), indent=2) + "\n")
    return p


def _write_text(p: Path, text: str) -> None:
    try:
        p.write_text(text, encoding="utf-8")
    except OSError as exc:
        raise CalibrationError(f"{p}: cannot write calibration file: {exc.strerror or exc}") from None
