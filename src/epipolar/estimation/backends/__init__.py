"""Robust estimators behind one interface.

A backend turns correspondences into candidate models; ``epipolar.estimation.fits`` validates the input,
converts thresholds, scores every candidate with our own residuals and builds the ``ModelFit``. So
residuals and inlier masks mean the same thing whatever backend produced the matrix.

``BACKENDS`` is the registry the options and the CLI read their choices from.
"""

from __future__ import annotations

from epipolar.estimation.backends.auto import AutoBackend
from epipolar.estimation.backends.base import Backend, RansacSettings, RawFit
from epipolar.estimation.backends.opencv import OpenCVBackend
from epipolar.estimation.backends.poselib import PoseLibBackend

BACKENDS: dict[str, Backend] = {
    "auto": AutoBackend(),
    "poselib": PoseLibBackend(),
    "opencv-usac-accurate": OpenCVBackend("opencv-usac-accurate"),
    "opencv-usac-magsac": OpenCVBackend("opencv-usac-magsac"),
    "opencv-ransac": OpenCVBackend("opencv-ransac"),
    "opencv-lmeds": OpenCVBackend("opencv-lmeds"),
}

#: Chosen by measurement (benchmarks/pose.py): PoseLib for E and H, USAC_ACCURATE + refinement for F.
DEFAULT_BACKEND = "auto"

__all__ = ["BACKENDS", "DEFAULT_BACKEND", "Backend", "RansacSettings", "RawFit"]
