"""Feature masks: which pixels of an image may hold keypoints (non-zero = use).

The guide masks known dynamic classes (people, cars, a static overlay) before matching when a
segmentation is at hand. A mask is an array or an image file of exactly its image's size; it is
scaled to the working copy the detector sees with nearest-neighbour interpolation, so no new
"partly masked" values appear at its edges.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from epipolar.errors import InputError
from epipolar.io.images import image_size, load_image


def load_mask(source: Any, name: str, size: tuple[int, int]) -> np.ndarray | None:
    """A (H, W) uint8 mask (255 = use, 0 = ignore) of an image of ``size``, or None for no mask.

    Args:
        source: None, an array (H, W) or (H, W, C) of any numeric dtype, or an image file path; any
            non-zero value (in any channel) means "detect here".
        name: argument name for messages ("mask1", "--masks", ...).
        size: (width, height) of the image the mask belongs to, px.

    Raises:
        InputError: a mask of another size than its image; ImageError for an unreadable file.
    """
    if source is None:
        return None
    if isinstance(source, (str, os.PathLike)):
        array = load_image(Path(source), name)
    elif isinstance(source, np.ndarray):
        array = np.asarray(source)
        if (
            array.ndim not in (2, 3)
            or array.size == 0
            or not (np.issubdtype(array.dtype, np.number) or array.dtype == bool)
        ):
            raise InputError(
                f"{name}: expected a (H, W) numeric mask array, got shape {array.shape} {array.dtype}"
            )
    else:
        raise InputError(f"{name}: expected a mask path or a numpy array, got {type(source).__name__}")
    found = image_size(array)
    if found != tuple(size):
        raise InputError(
            f"{name}: expected a mask of {size[0]}x{size[1]} (the size of its image), "
            f"got {found[0]}x{found[1]}"
        )
    use = array != 0 if array.ndim == 2 else np.any(array != 0, axis=2)
    return np.where(use, 255, 0).astype(np.uint8)


def working_mask(mask: np.ndarray | None, shape: tuple[int, int]) -> np.ndarray | None:
    """The mask at the working image's ``shape`` (H, W), nearest-neighbour (None stays None)."""
    if mask is None or mask.shape == tuple(shape):
        return mask
    return cv2.resize(mask, (shape[1], shape[0]), interpolation=cv2.INTER_NEAREST)


def mask_path(folder: str | Path | None, image_name: str) -> Path | None:
    """The mask file of an image in a masks folder: ``folder/<image stem>.png``, or None when absent."""
    if folder is None:
        return None
    candidate = Path(folder) / f"{Path(image_name).stem}.png"
    return candidate if candidate.is_file() else None
