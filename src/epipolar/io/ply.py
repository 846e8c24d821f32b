"""Binary PLY point clouds (little endian), readable by Open3D, MeshLab and CloudCompare.

Vertices carry ``x y z`` as float32 and, when colours are given, ``red green blue`` as uchar
(http://paulbourke.net/dataformats/ply/).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from epipolar.errors import InputError
from epipolar.io import atomic


def write_ply(path: str | os.PathLike[str], points: np.ndarray, colors: np.ndarray | None = None) -> Path:
    """Write (N, 3) points (any float dtype, stored float32) and optional (N, 3) uint8 RGB colours."""
    pts = np.asarray(points)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise InputError(f"points: expected shape (N, 3), got {pts.shape}")
    fields = [("x", "<f4"), ("y", "<f4"), ("z", "<f4")]
    header = ["ply", "format binary_little_endian 1.0", f"element vertex {len(pts)}"]
    header += [f"property float {name}" for name in "xyz"]
    if colors is not None:
        rgb = np.asarray(colors)
        if rgb.shape != pts.shape:
            raise InputError(f"colors: expected shape {pts.shape}, got {rgb.shape}")
        fields += [("red", "u1"), ("green", "u1"), ("blue", "u1")]
        header += [f"property uchar {name}" for name in ("red", "green", "blue")]
    header.append("end_header")
    vertices = np.empty(len(pts), dtype=fields)
    for i, axis in enumerate("xyz"):
        vertices[axis] = pts[:, i]
    if colors is not None:
        for i, name in enumerate(("red", "green", "blue")):
            vertices[name] = rgb[:, i]
    return atomic.write_bytes(path, ("\n".join(header) + "\n").encode("ascii") + vertices.tobytes())


def read_ply(path: str | os.PathLike[str]) -> tuple[np.ndarray, np.ndarray | None]:
    """Read a PLY written by :func:`write_ply`: (N, 3) float32 points and (N, 3) uint8 colours or None."""
    data = Path(path).read_bytes()
    end = data.find(b"end_header\n")
    if not data.startswith(b"ply\n") or end < 0:
        raise InputError(f"{path}: not a PLY file")
    header = data[:end].decode("ascii").splitlines()
    if "format binary_little_endian 1.0" not in header:
        raise InputError(f"{path}: only binary little-endian PLY is supported")
    count = next(int(line.split()[2]) for line in header if line.startswith("element vertex"))
    names = [line.split()[2] for line in header if line.startswith("property")]
    types = {"float": "<f4", "uchar": "u1"}
    dtype = [(line.split()[2], types[line.split()[1]]) for line in header if line.startswith("property")]
    vertices = np.frombuffer(data[end + len(b"end_header\n") :], dtype=dtype, count=count)
    points = np.stack([vertices[a] for a in "xyz"], axis=1).astype(np.float32)
    colors = None
    if "red" in names:
        colors = np.stack([vertices[c] for c in ("red", "green", "blue")], axis=1).astype(np.uint8)
    return points, colors
