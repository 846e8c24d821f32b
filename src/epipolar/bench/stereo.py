"""Dense stereo benchmark pieces: the pairs of ../shared/data/stereo with ground truth, and the metrics.

Metrics (docs/benchmarks.md, /work/shared/docs/BENCHMARKS.md): over GT-valid pixels,
bad-2.0 = share with |d - d_gt| > 2 px **or no value** (holes count as bad); density = share with a
value; EPE = mean |d - d_gt| over pixels with a value.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from epipolar.io.images import load_image
from epipolar.io.pfm import read_pfm


@dataclass(frozen=True)
class StereoPair:
    """A rectified pair: left / right BGR uint8 images and the left view's GT disparity (NaN unknown)."""

    name: str
    left: np.ndarray
    right: np.ndarray
    gt: np.ndarray
    calib: Path | None = None


def motorcycle_quarter(root: Path) -> StereoPair:
    """Middlebury 2014 Motorcycle (quarter size), GT from ``disp0GT.pfm`` (inf = unknown)."""
    folder = Path(root) / "stereo" / "middlebury2014_Q_motorcycle"
    gt = read_pfm(folder / "disp0GT.pfm")
    gt = np.where(np.isfinite(gt), gt, np.nan).astype(np.float32)
    return StereoPair(
        "Motorcycle (quarter)",
        load_image(folder / "im0.png"),
        load_image(folder / "im1.png"),
        gt,
        folder / "calib.txt",
    )


def aloe_full(root: Path) -> StereoPair:
    """Middlebury 2006 Aloe (full size), GT grey value = disparity px, 0 = unknown."""
    folder = Path(root) / "stereo" / "opencv_aloe_stereo"
    grey = cv2.imread(str(folder / "aloeGT.png"), cv2.IMREAD_GRAYSCALE).astype(np.float32)
    gt = np.where(grey > 0, grey, np.nan).astype(np.float32)
    return StereoPair("Aloe (full)", load_image(folder / "aloeL.jpg"), load_image(folder / "aloeR.jpg"), gt)


def disparity_metrics(disparity: np.ndarray, gt: np.ndarray, threshold: float = 2.0) -> dict:
    """bad-``threshold`` (%), density (%) and EPE (px) of ``disparity`` against ``gt`` (both (H, W))."""
    valid = np.isfinite(gt)
    error = np.abs(disparity[valid].astype(np.float64) - gt[valid])
    has_value = np.isfinite(error)
    bad = ~has_value | (np.where(has_value, error, 0.0) > threshold)
    return {
        "bad": 100.0 * float(bad.mean()),
        "density": 100.0 * float(has_value.mean()),
        "epe": float(error[has_value].mean()) if has_value.any() else float("nan"),
    }


def rectified_corner_dy(rig, left_views, right_views) -> np.ndarray:
    """|dy| (px) of every board corner seen in both images, after rectifying with the rig's R1 P1 R2 P2.

    ``left_views``, ``right_views``: ``stereo.calibrate.Views`` of the same image pairs.
    """
    dy = []
    for a, b in zip(left_views.detections, right_views.detections, strict=True):
        if a is None or b is None:
            continue
        r1 = rig.rectified_points(a.image_points.astype(np.float64), 1)
        r2 = rig.rectified_points(b.image_points.astype(np.float64), 2)
        dy.append(np.abs(r1[:, 1] - r2[:, 1]))
    return np.concatenate(dy) if dy else np.zeros(0)


def relative_depth_error(pair: StereoPair, disparity: np.ndarray) -> np.ndarray:
    """|Z - Z_gt| / Z_gt over the GT-valid pixels (NaN where ``disparity`` has no value), with the
    pair's Middlebury ``calib.txt`` (``Z = f B / (d + doffs)``)."""
    from epipolar.io.middlebury import read_middlebury_calib
    from epipolar.stereo.reconstruct import RectifiedGeometry, depth_from_disparity

    calib = read_middlebury_calib(pair.calib)
    K = calib.camera0.K
    geometry = RectifiedGeometry(calib.focal, K[0, 2], K[1, 2], calib.baseline, calib.doffs, "mm")
    valid = np.isfinite(pair.gt)
    gt_depth = depth_from_disparity(pair.gt, geometry)[valid]
    return np.abs(depth_from_disparity(disparity, geometry)[valid] - gt_depth) / gt_depth
