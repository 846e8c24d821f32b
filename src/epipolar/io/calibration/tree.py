"""Parsing a calibration file's text into a tree of plain values: OpenCV FileStorage, JSON, YAML.

OpenCV FileStorage YAML (``%YAML`` header or ``!!opencv-matrix`` tags) and XML go through
``cv2.FileStorage`` in memory; JSON through :mod:`json`; other YAML through PyYAML's safe loader
(every document of a ``ros2 topic echo`` dump is a message: the first is used).
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import yaml

from epipolar.errors import CalibrationError


def parse_tree(p: Path, text: str, wanted: set[str]) -> Any:
    """The file's top level as Python values (dicts, lists, numbers, strings, ndarrays).

    ``wanted``: FileStorage keys to convert (others are kept as None: files can hold large per-view
    matrices).
    """
    kind = _detect_format(p, text)
    if kind == "opencv":
        return _read_filestorage(p, text, wanted)
    if kind == "json":
        return _read_json(p, text)
    return _read_yaml(p, text)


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


def cv_reason(exc: BaseException) -> str:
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


def _read_filestorage(p: Path, text: str, wanted: set[str]) -> dict[str, Any]:
    # Read from memory: no second read, and no trouble with non-ASCII paths in OpenCV's C API.
    try:
        storage = cv2.FileStorage(text, cv2.FILE_STORAGE_READ | cv2.FILE_STORAGE_MEMORY)
    except Exception as exc:  # cv2.error, or SystemError wrapping one
        raise CalibrationError(f"{p}: malformed OpenCV FileStorage file: {cv_reason(exc)}") from None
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
            tree[key] = _node_value(root.getNode(key), p, key) if key in wanted else None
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
        raise CalibrationError(f"{p}: key '{key}': malformed value: {cv_reason(exc)}") from None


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
        # never yaml.load: calibration files come from anywhere. `rostopic echo` / `ros2 topic echo`
        # dumps end every message with "---": the first document is the camera.
        documents = [doc for doc in yaml.safe_load_all(text) if doc is not None]
        return documents[0] if documents else None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise CalibrationError(f"{p}: malformed YAML: {problem}{where}") from None
