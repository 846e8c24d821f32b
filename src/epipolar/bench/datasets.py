"""Readers for the ground-truth formats of the real test data (see ../shared/data/README.md).

The data itself is research-only and never part of the package: callers pass the folder.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from epipolar.camera import Camera
from epipolar.errors import CalibrationError


@dataclass(frozen=True)
class PosedImage:
    """One image with its camera and world pose.

    Attributes:
        path: the image file.
        camera: its intrinsics (and size).
        cam_from_world_R: (3, 3); cam_from_world_t: (3,), so ``X_cam = R X_world + t``.
    """

    path: Path
    camera: Camera
    cam_from_world_R: np.ndarray
    cam_from_world_t: np.ndarray


def relative_pose(a: PosedImage, b: PosedImage) -> tuple[np.ndarray, np.ndarray]:
    """Ground-truth ``cam2_from_cam1`` from image ``a`` (camera 1) to ``b`` (camera 2); t in world units."""
    R = b.cam_from_world_R @ a.cam_from_world_R.T
    t = b.cam_from_world_t - R @ a.cam_from_world_t
    return R, t


def read_strecha_camera(path: Path) -> tuple[Camera, np.ndarray, np.ndarray]:
    """Read a Strecha ``.camera`` file.

    Format (9 lines): K (3 rows), distortion (3 numbers, zero here), R = camera-to-world rotation
    (3 rows), C = camera centre in world, ``width height``. World to camera: ``x = R^T (X - C)``.

    Returns:
        (camera, cam_from_world_R, cam_from_world_t).
    """
    try:
        rows = [
            [float(v) for v in line.split()] for line in Path(path).read_text().splitlines() if line.strip()
        ]
        K = np.array(rows[0:3])
        R_c2w = np.array(rows[4:7])
        C = np.array(rows[7])
        width, height = (int(v) for v in rows[8])
    except (OSError, ValueError, IndexError) as exc:
        raise CalibrationError(f"{path}: not a Strecha .camera file ({exc})") from None
    camera = Camera(K=K, image_size=(width, height), name=Path(path).name)
    R = R_c2w.T
    return camera, R, -R @ C


def strecha_images(root: Path) -> list[PosedImage]:
    """All images of a Strecha scene folder (``images/NNNN.jpg`` + ``gt_dense_cameras``)."""
    root = Path(root)
    out = []
    for image in sorted((root / "images").glob("*.jpg")):
        camera, R, t = read_strecha_camera(root / "gt_dense_cameras" / f"{image.name}.camera")
        out.append(PosedImage(image, camera, R, t))
    return out
