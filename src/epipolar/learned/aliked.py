"""ALIKED keypoints and descriptors (Zhao et al., "ALIKED: A Lighter Keypoint and Descriptor Extraction
Network via Deformable Transformation", IEEE TIM 2023) on one grayscale image, with kornia's network.

ALIKED scores every pixel and refines each score peak to sub-pixel inside its non-maximum-suppression
window (a soft-argmax); its descriptors are sampled at deformable positions around the keypoint. The
image is padded to a multiple of 32 inside the network, never resized, so keypoints are in ``gray``'s
pixels. The network was trained on colour; a grey image is given as three equal channels (kornia's
own handling of a one-channel input).
"""

from __future__ import annotations

import numpy as np

#: LightGlue's ALIKED configuration: non-maximum suppression over a 5x5 window (radius 2).
NMS_RADIUS = 2
#: Smaller images have no 32-px cell for the backbone's coarsest level; nothing is detected there.
MIN_SIDE = 32


def detect(gray: np.ndarray, max_features: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """ALIKED on a (H, W) uint8 image.

    Args:
        gray: (H, W) uint8.
        max_features: keep the ``max_features`` strongest score maxima (top-k mode: a peak need
            not pass a score threshold). LightGlue's default threshold mode (0.2) keeps far fewer on
            low-texture indoor images (ScanNet: 400-1100 of 2048), and fewer keypoints matched worse
            there (the closing note of session 8).

    Returns:
        ``(pts, descriptors, scores)``: (K, 2) float64 sub-pixel (x, y) of ``gray`` (pixel centres at
        integers), (K, 128) float32 unit-length descriptors, (K,) float64 scores, strongest first.
    """
    import torch
    from kornia.color import grayscale_to_rgb
    from kornia.feature.aliked.aliked import DKD

    from epipolar.learned.models import load_aliked

    height, width = gray.shape
    if min(height, width) < MIN_SIDE or max_features < 1:
        return np.zeros((0, 2)), np.zeros((0, 128), np.float32), np.zeros(0)
    models = load_aliked()
    tensor = torch.from_numpy(np.ascontiguousarray(gray)).to(models.device, torch.float32)[None, None] / 255.0
    # The budget varies per call, so the peak finder is built here instead of mutating the shared
    # model's (Dask threads share one loaded model).
    peaks = DKD(radius=NMS_RADIUS, top_k=max_features, scores_th=0.0, n_limit=max_features)
    with torch.inference_mode():
        # channels_last: kornia's faster layout for the descriptor head's sampling on a CPU.
        feature_map, score_map = models.aliked.extract_dense_map(
            grayscale_to_rgb(tensor), channels_last=models.device.type == "cpu"
        )
        keypoints, scores, _ = peaks(score_map)
        descriptors, _ = models.aliked.desc_head(feature_map, keypoints)
    # Normalized [-1, 1] coordinates with the corners at pixel centres (align_corners=True).
    normalized = keypoints[0].double().cpu().numpy()
    pts = (normalized + 1.0) / 2.0 * np.array([width - 1, height - 1])
    scores = scores[0].double().cpu().numpy()
    descriptors = descriptors[0].float().cpu().numpy()
    order = np.argsort(-scores, kind="stable")
    return pts[order], descriptors[order], scores[order]
