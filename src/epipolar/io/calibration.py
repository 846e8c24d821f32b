"""Read and write camera calibration files.

Formats read by :func:`load_camera` (detected from the content, then the extension):

- OpenCV FileStorage YAML (``%YAML`` header, ``!!opencv-matrix`` nodes) and XML, as written by
  ``cv2.FileStorage``, OpenCV's calibration samples and :func:`save_camera`; mono files
  (``camera_matrix`` ...) and stereo files (``K1``/``M1``, ``D1``, ``K2``/``M2``, ``D2``).
- ROS ``camera_info`` YAML (``camera_calibration_parsers``: ``camera_matrix: {rows, cols, data}``,
  ``distortion_model``, ``distortion_coefficients``, ``image_width``, ``image_height``,
  ``camera_name``) and ROS 1 / ROS 2 ``CameraInfo`` message dumps (``K``/``k``, ``D``/``d``, ``width``,
  ``height``).
- JSON: ``{"fx", "fy", "cx", "cy", "dist", "width", "height"}`` or ``{"K": 3x3, "dist", "image_size"}``
  (the latter is :meth:`Camera.to_dict`, written by :func:`save_camera_json`).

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
import yaml

from epipolar.camera import Camera
from epipolar.errors import CalibrationError, InputError

# Key spellings, in order of preference. ROS 2 message dumps use lower-case k / d.
K_KEYS = ("camera_matrix", "cameraMatrix", "K", "M", "k")
DIST_KEYS = ("distortion_coefficients", "dist_coeffs", "distCoeffs", "D", "dist", "d")
STEREO_KEYS = {"left": (("K1", "M1"), ("D1",)), "right": (("K2", "M2"), ("D2",))}
SIZE_PAIRS = (("image_width", "image_height"), ("width", "height"))
SIZE_KEYS = ("image_size", "imageSize")
NAME_KEYS = ("camera_name", "name")
FX_KEYS = ("fx", "fy", "cx", "cy")

# ROS distortion_model values that are OpenCV's radial-tangential model. "equidistant" (fisheye)
# is a different model that cv2.undistortPoints would silently misapply, so it is refused.
_OPENCV_MODELS = {"", "plumb_bob", "rational_polynomial", "radtan", "radial-tangential"}
_FISHEYE_MODELS = {"equidistant", "fisheye", "kannala_brandt", "kannala-brandt"}

_WANTED = set(K_KEYS + DIST_KEYS + SIZE_KEYS + NAME_KEYS + FX_KEYS + ("distortion_model",))
_WANTED |= {key for pair in SIZE_PAIRS for key in pair}
_WANTED |= {key for keys in STEREO_KEYS.values() for group in keys for key in group}


# ------------------------------------------------------------------------------------------ reading
def load_camera(path: str | os.PathLike[str], which: str | None = None) -> Camera:
    """Load a camera (K, distortion, image size, name) from a calibration file.

    Parameters
    ----------
    path : str or PathLike
        OpenCV FileStorage YAML / XML, ROS camera_info YAML or JSON file (see the module docstring).
    which : {"left", "right"}, optional
        Camera to take from a stereo file (``K1``/``K2``...); default ``"left"``. ``"right"`` on a
        mono file is an error.

    Returns
    -------
    Camera
        ``K`` (3, 3) px, ``dist`` (k,) OpenCV coefficients, ``image_size`` (width, height) px when the
        file gives it, ``name`` from ``camera_name`` / ``name`` or else the file stem (plus
        ``":left"`` / ``":right"`` for stereo files).

    Raises
    ------
    CalibrationError
        Missing or unreadable file, unknown format, missing camera matrix (the message lists the keys
        found), wrong matrix shape, non-finite values, non-positive focal length, unsupported
        distortion model, principal point outside the image.
    """
    if which not in (None, "left", "right"):
        raise CalibrationError(f"which: expected 'left', 'right' or None, got {which!r}")
    p = _check_file(path)
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise CalibrationError(f"{p}: cannot read calibration file: {exc.strerror or exc}") from None
    if not raw.strip():
        raise CalibrationError(f"{p}: calibration file is empty")
    try:
        text = raw.decode("utf-8-sig")
    except UnicodeDecodeError:
        message = f"{p}: expected a text calibration file (YAML, XML or JSON), got binary data"
        raise CalibrationError(message) from None
    kind = _detect_format(p, text)
    if kind == "opencv":
        tree = _read_filestorage(p, text)
    elif kind == "json":
        tree = _read_json(p, text)
    else:
        tree = _read_yaml(p, text)
    if not isinstance(tree, Mapping):
        raise CalibrationError(
            f"{p}: unknown calibration format: expected an OpenCV FileStorage YAML/XML, ROS camera_info "
            f"YAML or JSON mapping, got a {type(tree).__name__}"
        )
    return _camera_from_tree(tree, p, which)


def _check_file(path: Any) -> Path:
    if not isinstance(path, (str, os.PathLike)):
        raise CalibrationError(f"path: expected a file path, got {type(path).__name__}")
    p = Path(path)
    if not p.exists():
        raise CalibrationError(f"{p}: calibration file not found")
    if p.is_dir():
        raise CalibrationError(f"{p}: expected a calibration file, got a directory")
    return p


def _detect_format(p: Path, text: str) -> str:
    head = text.lstrip()
    suffix = p.suffix.lower()
    # OpenCV writes "%YAML:1.0" (4.x) or "%YAML 1.2" (5.x); its "!!opencv-matrix" tags make PyYAML's
    # safe loader fail, so anything carrying them goes to FileStorage too.
    if head.startswith("%YAML") or "!!opencv-" in text:
        return "opencv"
    if head.startswith("<") or suffix == ".xml":
        return "opencv"
    if head.startswith("{") or suffix == ".json":
        return "json"
    return "yaml"


def _cv_reason(exc: BaseException) -> str:
    """One line from a cv2 error (FileStorage wraps it in a SystemError whose cause is the cv2.error)."""
    inner = exc.__cause__ or exc.__context__ or exc
    lines = str(inner).strip().splitlines()
    text = lines[0] if lines else type(inner).__name__
    # OpenCV 5.1 puts the parser's message where the function name goes: "... in function '(5): msg'".
    match = re.search(r"in function '[^']*?\((\d+)\): (.*)'$", text)
    if match:
        return f"line {match.group(1)}: {match.group(2)}"
    match = re.search(r"error: \(-?\d+:[^)]*\) (.*)$", text)
    return match.group(1) if match else text


def _read_filestorage(p: Path, text: str) -> dict[str, Any]:
    # Read from memory: no second read, and no trouble with non-ASCII paths in OpenCV's C API.
    try:
        storage = cv2.FileStorage(text, cv2.FILE_STORAGE_READ | cv2.FILE_STORAGE_MEMORY)
    except Exception as exc:  # cv2.error, or SystemError wrapping one
        raise CalibrationError(f"{p}: malformed OpenCV FileStorage file: {_cv_reason(exc)}") from None
    try:
        if not storage.isOpened():
            raise CalibrationError(f"{p}: OpenCV FileStorage could not open the file")
        # OpenCV 5.1: keep `storage` alive in a variable while nodes are used (a temporary raises).
        root = storage.root()
        if not root.isMap():
            raise CalibrationError(f"{p}: unknown calibration format: the top level is not a mapping")
        tree: dict[str, Any] = {}
        for key in root.keys():
            # Only convert the keys we may use: files can hold large per-view matrices.
            tree[key] = _node_value(root.getNode(key), p, key) if key in _WANTED else None
        return tree
    finally:
        storage.release()


def _node_value(node: Any, p: Path, key: str) -> Any:
    """A FileNode as plain Python: dict, list, float, int, str, None, or ndarray for opencv-matrix."""
    try:
        if node.isMap():
            keys = node.keys()
            if "dt" in keys and "data" in keys:  # !!opencv-matrix / !!opencv-nd-matrix
                _check_matrix_node(node, p, key)
                matrix = node.mat()
                if matrix is None:  # an empty matrix (rows: 0) comes back as None
                    return np.zeros(0)
                return np.asarray(matrix, dtype=np.float64)
            return {sub: _node_value(node.getNode(sub), p, f"{key}.{sub}") for sub in keys}
        if node.isSeq():
            # .mat() fails on plain YAML sequences in OpenCV 5.1: read them element by element.
            return [_node_value(node.at(i), p, f"{key}[{i}]") for i in range(node.size())]
        if node.isInt():
            return int(node.real())
        if node.isReal():
            return float(node.real())
        if node.isString():
            return node.string()
        return None
    except CalibrationError:
        raise
    except Exception as exc:
        raise CalibrationError(f"{p}: key '{key}': malformed value: {_cv_reason(exc)}") from None


def _check_matrix_node(node: Any, p: Path, key: str) -> None:
    # node.mat() reports a size mismatch as a bare assertion ("nelems == m.total()*m.channels()"):
    # check it first to say what is wrong.
    if "rows" not in node.keys() or "cols" not in node.keys():
        return  # opencv-nd-matrix ("sizes"): leave it to OpenCV
    rows, cols = node.getNode("rows").real(), node.getNode("cols").real()
    dt = node.getNode("dt").string() if node.getNode("dt").isString() else ""
    channels = int(dt[:-1]) if len(dt) > 1 and dt[:-1].isdigit() else 1
    data = node.getNode("data")
    count = data.size() if data.isSeq() else 1
    if rows * cols * channels != count:
        shape = f"{rows:g}x{cols:g}" + (f"x{channels}" if channels > 1 else "")
        message = f"{p}: key '{key}': malformed opencv-matrix: {shape} but data has {count} values"
        raise CalibrationError(message)


def _read_json(p: Path, text: str) -> Any:
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        where = f"line {exc.lineno}, column {exc.colno}"
        raise CalibrationError(f"{p}: malformed JSON: {exc.msg} at {where}") from None


def _read_yaml(p: Path, text: str) -> Any:
    try:
        return yaml.safe_load(text)  # never yaml.load: calibration files come from anywhere
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise CalibrationError(f"{p}: malformed YAML: {problem}{where}") from None


# ----------------------------------------------------------------------------------- interpreting
def _first(tree: Mapping[str, Any], keys: tuple[str, ...]) -> str | None:
    return next((key for key in keys if key in tree and tree[key] is not None), None)


def _numbers(value: Any, p: Path, key: str) -> np.ndarray:
    """A matrix value in any of the supported spellings, as a float64 array."""
    if isinstance(value, Mapping):  # ROS {rows, cols, data} or OpenCV JSON {type_id, rows, cols, dt, data}
        if "data" not in value:
            found = ", ".join(map(str, value)) or "none"
            message = f"{p}: key '{key}': expected a matrix with 'data', got a mapping with {found}"
            raise CalibrationError(message)
        array = _numbers(value["data"], p, f"{key}.data").reshape(-1)
        rows, cols = value.get("rows"), value.get("cols")
        if rows is not None and cols is not None:
            try:
                rows, cols = int(rows), int(cols)
            except (TypeError, ValueError):
                raise CalibrationError(f"{p}: key '{key}': expected integer rows and cols") from None
            if rows * cols != array.size:
                raise CalibrationError(
                    f"{p}: key '{key}': rows x cols = {rows}x{cols} but data has {array.size} values"
                )
            array = array.reshape(rows, cols)
        return array
    if isinstance(value, (str, bytes, bool)):
        raise CalibrationError(f"{p}: key '{key}': expected numbers, got {value!r:.60}")
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise CalibrationError(f"{p}: key '{key}': expected numbers, got {value!r:.60}") from None
    return array


def _matrix3(value: Any, p: Path, key: str) -> np.ndarray:
    array = _numbers(value, p, key)
    if array.ndim == 1 and array.size == 9:  # ROS message dumps store K row-major, flat
        array = array.reshape(3, 3)
    if array.shape != (3, 3):
        raise CalibrationError(f"{p}: key '{key}': expected a 3x3 camera matrix, got shape {array.shape}")
    if not np.all(np.isfinite(array)):
        raise CalibrationError(f"{p}: key '{key}': expected finite values, found NaN or inf")
    return array


def _scalar(value: Any, p: Path, key: str) -> float:
    numeric = isinstance(value, (int, float, np.integer, np.floating))
    if isinstance(value, (bool, np.bool_)) or not numeric:
        raise CalibrationError(f"{p}: key '{key}': expected a number, got {value!r:.60}")
    if not np.isfinite(value):
        raise CalibrationError(f"{p}: key '{key}': expected a finite number, got {value}")
    return float(value)


def _size(tree: Mapping[str, Any], p: Path) -> tuple[int, int] | None:
    values: tuple[Any, Any] | None = None
    label = ""
    for wkey, hkey in SIZE_PAIRS:
        if wkey in tree or hkey in tree:
            present, missing = (wkey, hkey) if wkey in tree else (hkey, wkey)
            if missing not in tree:
                raise CalibrationError(f"{p}: key '{missing}' missing (found '{present}')")
            values, label = (tree[wkey], tree[hkey]), f"{wkey}, {hkey}"
            break
    if values is None:
        skey = _first(tree, SIZE_KEYS)
        if skey is None:
            return None
        array = _numbers(tree[skey], p, skey).reshape(-1)
        if array.size != 2:
            raise CalibrationError(f"{p}: key '{skey}': expected [width, height], got {array.size} values")
        values, label = (array[0], array[1]), skey
    w, h = (_scalar(v, p, label) for v in values)
    if w == 0 and h == 0:  # ROS leaves an uncalibrated CameraInfo at width = height = 0: unknown
        return None
    if w <= 0 or h <= 0 or w != int(w) or h != int(h):
        message = f"{p}: key '{label}': expected positive integer width and height, got {w:g}, {h:g}"
        raise CalibrationError(message)
    return int(w), int(h)


def _camera_from_tree(tree: Mapping[str, Any], p: Path, which: str | None) -> Camera:
    found = ", ".join(map(str, tree)) or "none"
    stereo = _first(tree, ("K1", "M1", "K2", "M2")) is not None
    mono = _first(tree, K_KEYS) is not None or all(key in tree for key in FX_KEYS)
    side = None
    if stereo and (which is not None or not mono):
        side = which or "left"
        k_keys, d_keys = STEREO_KEYS[side]
    else:
        if which == "right":
            message = f"{p}: no right camera (expected K2 or M2 for a stereo file); keys found: {found}"
            raise CalibrationError(message)
        k_keys, d_keys = K_KEYS, DIST_KEYS

    k_key = _first(tree, k_keys)
    if k_key is not None:
        K = _matrix3(tree[k_key], p, k_key)
    elif side is None and any(key in tree for key in FX_KEYS):
        missing = [key for key in FX_KEYS if key not in tree]
        if missing:
            raise CalibrationError(f"{p}: key(s) {', '.join(missing)} missing (found {found})")
        k_key = "fx, fy, cx, cy"
        fx, fy, cx, cy = (_scalar(tree[key], p, key) for key in FX_KEYS)
        K = np.array([[fx, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])
    else:
        alternatives = " | ".join(k_keys) + (" (or fx, fy, cx, cy)" if side is None else "")
        message = f"{p}: no camera matrix: expected a key {alternatives}; keys found: {found}"
        raise CalibrationError(message)

    if K[2, 2] != 0:
        K = K / K[2, 2]
    if K[0, 0] <= 0 or K[1, 1] <= 0:
        raise CalibrationError(
            f"{p}: key '{k_key}': expected positive focal lengths, got fx={K[0, 0]:g}, fy={K[1, 1]:g}"
        )

    d_key = _first(tree, d_keys)
    dist = np.zeros(0)
    if d_key is not None:
        dist = _numbers(tree[d_key], p, d_key).reshape(-1)
        if not np.all(np.isfinite(dist)):
            raise CalibrationError(f"{p}: key '{d_key}': expected finite values, found NaN or inf")
    model = tree.get("distortion_model")
    if model is not None:
        if not isinstance(model, str) or model.lower() not in _OPENCV_MODELS | _FISHEYE_MODELS:
            raise CalibrationError(
                f"{p}: key 'distortion_model': expected plumb_bob or rational_polynomial, got {model!r}"
            )
        if model.lower() in _FISHEYE_MODELS:
            raise CalibrationError(
                f"{p}: key 'distortion_model': {model!r} (fisheye) is not supported; expected plumb_bob or "
                "rational_polynomial (undistort fisheye images with cv2.fisheye first)"
            )

    size = _size(tree, p)
    if size is not None:
        w, h = size
        # Pixel centres at integers: the image spans [-0.5, w - 0.5]; allow the edges themselves.
        if not (-0.5 <= K[0, 2] <= w - 0.5 and -0.5 <= K[1, 2] <= h - 0.5):
            raise CalibrationError(
                f"{p}: key '{k_key}': principal point ({K[0, 2]:g}, {K[1, 2]:g}) lies outside the "
                f"{w}x{h} image"
            )

    name_key = _first(tree, NAME_KEYS)
    name = tree[name_key] if name_key is not None and isinstance(tree[name_key], str) else ""
    if not name:
        name = p.stem
    if side is not None:
        name = f"{name}:{side}"
    try:
        return Camera(K, dist, size, name)
    except InputError as exc:
        # Camera's messages name its own argument ("dist: ...", "K: ..."): name the file's key instead.
        label, _, reason = str(exc).partition(": ")
        key = d_key if label == "dist" else k_key
        raise CalibrationError(f"{p}: key '{key}': {reason or exc}") from None


# ------------------------------------------------------------------------------------------ writing
def save_camera(camera: Camera, path: str | os.PathLike[str]) -> Path:
    """Write a camera as an OpenCV FileStorage file that ``cv2.FileStorage`` and :func:`load_camera` read.

    Keys: ``camera_matrix`` (3x3 opencv-matrix, px), ``distortion_coefficients`` (k x 1), and when
    known ``image_width`` / ``image_height`` (px) and ``camera_name``. YAML, or XML when the path
    ends in ``.xml``.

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
        storage.write("distortion_coefficients", np.ascontiguousarray(camera.dist.reshape(-1, 1)))
        if camera.image_size is not None:
            storage.write("image_width", int(camera.image_size[0]))
            storage.write("image_height", int(camera.image_size[1]))
        if camera.name:
            storage.write("camera_name", camera.name)
        text = storage.releaseAndGetString()
    except Exception as exc:
        raise CalibrationError(f"{p}: OpenCV could not serialize the camera: {_cv_reason(exc)}") from None
    _write_text(p, text)
    return p


def save_camera_json(camera: Camera, path: str | os.PathLike[str]) -> Path:
    """Write :meth:`Camera.to_dict` as JSON (``K`` 3x3 px, ``dist``, ``image_size`` [w, h], ``name``)."""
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
