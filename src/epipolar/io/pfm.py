"""Portable Float Map (PFM) read and write: float32 images such as disparity and depth maps.

Format (http://www.pauldebevec.com/Research/HDR/PFM/): a text header ``Pf`` (1 channel) or ``PF``
(3 channels), ``width height``, then a scale whose sign gives the byte order (negative = little
endian) and whose magnitude is free; then rows of float32 stored **bottom to top**.

We read it ourselves because ``cv2.imread`` divides the values by the header scale (Middlebury files
store 1/255, so values come out x255). The scale magnitude carries no unit here: values are returned as
stored. ``inf`` (Middlebury's "unknown") is kept; callers decide what non-finite means.
"""

from __future__ import annotations

import os
import re
from pathlib import Path

import numpy as np

from epipolar.errors import ImageError, InputError
from epipolar.io import atomic

_HEADER = re.compile(rb"\A(P[Ff])\s+(\d+)\s+(\d+)\s+([-+0-9.eE]+)\s")


def read_pfm(path: str | os.PathLike[str]) -> np.ndarray:
    """Read a PFM file.

    Returns
    -------
    ndarray of shape (H, W) or (H, W, 3), float32
        Rows top to bottom (image order), values as stored (``inf`` / NaN kept).
    """
    p = Path(path)
    try:
        data = p.read_bytes()
    except FileNotFoundError:
        raise ImageError(f"{p}: file not found") from None
    except OSError as exc:
        raise ImageError(f"{p}: cannot read: {exc.strerror or exc}") from None
    match = _HEADER.match(data[:256])
    if match is None:
        raise ImageError(f"{p}: not a PFM file (expected a 'Pf' or 'PF' header)")
    kind, width, height, scale_text = match.groups()
    width, height = int(width), int(height)
    try:
        scale = float(scale_text)
    except ValueError:
        raise ImageError(f"{p}: PFM scale is not a number: {scale_text!r}") from None
    if width <= 0 or height <= 0 or scale == 0:
        raise ImageError(f"{p}: PFM header has size {width}x{height} and scale {scale}")
    channels = 3 if kind == b"PF" else 1
    count = width * height * channels
    body = data[match.end() :]
    if len(body) < 4 * count:
        raise ImageError(f"{p}: truncated PFM: {len(body)} bytes of data, expected {4 * count}")
    dtype = np.dtype("<f4" if scale < 0 else ">f4")
    values = np.frombuffer(body, dtype=dtype, count=count).astype(np.float32)
    shape = (height, width, channels) if channels == 3 else (height, width)
    return np.ascontiguousarray(values.reshape(shape)[::-1])


def write_pfm(path: str | os.PathLike[str], image: np.ndarray) -> Path:
    """Write ``image`` ((H, W) or (H, W, 3), any real dtype, converted to float32) as little-endian PFM.

    Non-finite values are written as they are (NaN / inf). Returns the path written.
    """
    array = np.asarray(image)
    if array.ndim not in (2, 3) or (array.ndim == 3 and array.shape[2] != 3) or array.size == 0:
        raise InputError(f"image: expected shape (H, W) or (H, W, 3), got {array.shape}")
    if not np.issubdtype(array.dtype, np.floating) and not np.issubdtype(array.dtype, np.integer):
        raise InputError(f"image: expected real numbers, got dtype {array.dtype}")
    height, width = array.shape[:2]
    kind = "PF" if array.ndim == 3 else "Pf"
    header = f"{kind}\n{width} {height}\n-1.0\n".encode("ascii")
    body = np.ascontiguousarray(array[::-1], dtype="<f4").tobytes()
    return atomic.write_bytes(path, header + body)
