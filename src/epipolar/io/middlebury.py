"""Middlebury stereo ``calib.txt``: the two cameras, baseline and disparity offset of a rectified pair.

Format (https://vision.middlebury.edu/stereo/data/scenes2014/): ``key=value`` lines, among them
``cam0=[f 0 cx0; 0 f cy; 0 0 1]``, ``cam1=[...]``, ``doffs`` (px, ``cx1 - cx0``), ``baseline`` (mm),
``width``, ``height``, ``ndisp``, ``vmin``, ``vmax``. Depth of a left-image pixel with disparity ``d``:
``Z = baseline * f / (d + doffs)``, in the baseline's unit (mm).
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from epipolar.camera import Camera
from epipolar.errors import CalibrationError


@dataclass(frozen=True)
class MiddleburyCalib:
    """A Middlebury ``calib.txt``.

    Attributes:
        camera0, camera1: left / right cameras (K in px, image size when given).
        baseline: distance between the optical centres, mm.
        doffs: x difference of the principal points ``cx1 - cx0``, px.
        ndisp, vmin, vmax: the dataset's disparity bound and range (px), None when absent.
    """

    camera0: Camera
    camera1: Camera
    baseline: float
    doffs: float
    ndisp: int | None = None
    vmin: float | None = None
    vmax: float | None = None

    @property
    def focal(self) -> float:
        """Focal length f in px (``cam0[0, 0]``)."""
        return float(self.camera0.K[0, 0])


_MATRIX = re.compile(r"^\[(.*)\]$")


def read_middlebury_calib(path: str | os.PathLike[str]) -> MiddleburyCalib:
    """Read a Middlebury ``calib.txt``; CalibrationError naming the key when something is missing."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8", errors="replace")
    except FileNotFoundError:
        raise CalibrationError(f"{p}: file not found") from None
    except OSError as exc:
        raise CalibrationError(f"{p}: cannot read: {exc.strerror or exc}") from None
    values: dict[str, str] = {}
    for line in text.splitlines():
        key, sep, value = line.partition("=")
        if sep:
            values[key.strip()] = value.strip()

    def matrix(key: str) -> np.ndarray:
        if key not in values:
            raise CalibrationError(f"{p}: no '{key}=' line (is this a Middlebury calib.txt?)")
        found = _MATRIX.match(values[key])
        try:
            numbers = [float(v) for v in re.split(r"[\s;,]+", found.group(1).strip())] if found else []
        except ValueError:
            numbers = []
        if len(numbers) != 9:
            raise CalibrationError(f"{p}: {key}: expected a 3x3 matrix '[f 0 cx; 0 f cy; 0 0 1]'")
        return np.array(numbers).reshape(3, 3)

    def number(key: str, required: bool = True) -> float | None:
        if key not in values:
            if required:
                raise CalibrationError(f"{p}: no '{key}=' line (is this a Middlebury calib.txt?)")
            return None
        try:
            return float(values[key])
        except ValueError:
            raise CalibrationError(f"{p}: {key}: expected a number, got {values[key]!r}") from None

    K0, K1 = matrix("cam0"), matrix("cam1")
    width, height = number("width", False), number("height", False)
    size = (int(width), int(height)) if width and height else None
    baseline = number("baseline")
    if baseline <= 0:
        raise CalibrationError(f"{p}: baseline: expected a positive length (mm), got {baseline}")
    ndisp = number("ndisp", False)
    return MiddleburyCalib(
        camera0=Camera(K0, image_size=size, name="cam0"),
        camera1=Camera(K1, image_size=size, name="cam1"),
        baseline=baseline,
        doffs=number("doffs"),
        ndisp=int(ndisp) if ndisp is not None else None,
        vmin=number("vmin", False),
        vmax=number("vmax", False),
    )
