"""XFeat keypoints and descriptors (Potje et al., "XFeat: Accelerated Features for Lightweight Image
Matching", CVPR 2024) on one grayscale image."""

from __future__ import annotations

import cv2
import numpy as np

#: XFeat's backbone downsamples by 32 in total: the image is resized to a multiple of it, as the
#: reference implementation does (it resizes, it does not crop or pad).
STRIDE = 32
#: The reference implementation's keypoint-heatmap threshold.
DETECTION_THRESHOLD = 0.05


def detect(gray: np.ndarray, max_features: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """XFeat on a (H, W) uint8 image.

    Args:
        gray: (H, W) uint8.
        max_features: keep the strongest this many keypoints.

    Returns:
        ``(pts, descriptors, scores)``: (K, 2) float64 pixel (x, y) of ``gray`` (pixel centres at
        integers), (K, 64) float32 unit-length descriptors, (K,) float64 scores, strongest first.
        K = 0 when a side is shorter than 32 px.
    """
    import torch

    from epipolar.learned.models import load_models

    height, width = gray.shape
    h32, w32 = (height // STRIDE) * STRIDE, (width // STRIDE) * STRIDE
    if h32 == 0 or w32 == 0:
        return np.zeros((0, 2)), np.zeros((0, 64), np.float32), np.zeros(0)
    models = load_models()
    resized = gray if (h32, w32) == gray.shape else cv2.resize(gray, (w32, h32), interpolation=cv2.INTER_AREA)
    tensor = torch.from_numpy(resized).to(models.device, torch.float32)[None, None] / 255.0
    found = models.xfeat.detectAndCompute(tensor, top_k=max_features, detection_threshold=DETECTION_THRESHOLD)
    out = found[0]
    pts = out["keypoints"].cpu().numpy().astype(np.float64)
    # Heatmap pixel i is pixel i of the resized image; map back with the pixel-centre convention.
    sx, sy = w32 / width, h32 / height
    pts = (pts + 0.5) / np.array([sx, sy]) - 0.5
    descriptors = out["descriptors"].cpu().numpy().astype(np.float32)
    scores = out["scores"].cpu().numpy().astype(np.float64)
    order = np.argsort(-scores, kind="stable")
    return pts[order], descriptors[order], scores[order]
