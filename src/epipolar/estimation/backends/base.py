"""The backend interface: what every robust estimator must provide."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np


@dataclass(frozen=True)
class RansacSettings:
    """Settings every backend understands.

    Attributes:
        seed: random seed; the same seed and input give the same model.
        confidence: RANSAC success probability.
        max_iterations: upper bound on RANSAC iterations.
        min_iterations: lower bound on RANSAC iterations. 0 lets the adaptive stopping rule end the
            search as soon as ``confidence`` is reached. PoseLib's own default of 1000 costs 8-10x
            the time at the same AUC on both pose sets of benchmarks/pose.py (LO-RANSAC's local
            optimization finds the model long before the 1000th sample).
        trials_multiplier: PoseLib multiplies the adaptive number of iterations by this (its default
            is 3); 1 is the textbook stopping rule at ``confidence``.
        progressive: PROSAC sampling (Chum & Matas 2005) in PoseLib: minimal samples are drawn from
            the first matches first, so matches should come best first, as ``features.match`` returns
            them (by descriptor distance); in any other order it is close to uniform sampling.
            Measured on analyze's own matches (SIFT 2000, 512 px), AUC@5 over seeds 0-4 (mean):
            uniform x3 95.8, x2 95.1 (93.0-96.4), x1 93.8 on fountain; PROSAC x2 95.6, x1 95.4
            (95.1-95.7), and 92.7-93.0 on KITTI for all. On the fixed SIFT 4000 matches all of them
            equal PoseLib's defaults except uniform x1 (-0.1 on KITTI). PROSAC x1 is the fastest.
        refine: polish every model with a non-linear refinement on its inliers (PoseLib's
            ``refine_relative_pose`` / ``refine_fundamental`` / ``refine_homography``) when the
            backend does not do it itself (OpenCV).
    """

    seed: int = 0
    confidence: float = 0.9999
    max_iterations: int = 10000
    min_iterations: int = 0
    trials_multiplier: float = 1.0
    progressive: bool = True
    refine: bool = True


@dataclass(frozen=True)
class RawFit:
    """What a backend returns before scoring.

    Attributes:
        candidates: (3, 3) candidate models (OpenCV can return several stacked); empty on failure.
        iterations: iterations the backend reported, if any.
        message: why it failed, when ``candidates`` is empty.
        R, t: cam2_from_cam1 pose for an E fit when the backend computed one (PoseLib).
        refined: the model already ends with a non-linear refinement on its inliers (PoseLib);
            otherwise ``epipolar.estimation.fits`` polishes it (``backends.refine``).
        backend: the estimator that produced it when it is not the backend called (``auto``).
    """

    candidates: list[np.ndarray] = field(default_factory=list)
    iterations: int | None = None
    message: str = ""
    R: np.ndarray | None = None
    t: np.ndarray | None = None
    refined: bool = False
    backend: str = ""


class Backend(Protocol):
    """A robust estimator of F, E and H.

    All points are (N, 2) float64 pixels; E's points are already undistorted, with K1, K2 (3, 3)
    pinhole intrinsics. ``threshold_px`` is in pixels of the images; a backend that works in
    normalized coordinates converts it itself.
    """

    name: str

    def fundamental(
        self, pts1: np.ndarray, pts2: np.ndarray, threshold_px: float, settings: RansacSettings
    ) -> RawFit: ...

    def essential(
        self,
        pts1: np.ndarray,
        pts2: np.ndarray,
        K1: np.ndarray,
        K2: np.ndarray,
        threshold_px: float,
        settings: RansacSettings,
    ) -> RawFit: ...

    def homography(
        self, pts1: np.ndarray, pts2: np.ndarray, threshold_px: float, settings: RansacSettings
    ) -> RawFit: ...
