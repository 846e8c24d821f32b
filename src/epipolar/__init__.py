"""epipolar: two-view geometry you can trust.

``analyze(image1, image2, camera1, camera2)`` runs the whole pipeline and returns a ``TwoViewResult``
whose ``diagnosis`` says whether to believe it; ``estimate_pose(pts1, pts2, K1, K2)`` and
``estimate_fundamental(pts1, pts2)`` run its estimators on correspondences you already have.
Conventions: docs/conventions.md.
"""

from importlib import metadata as _metadata

from epipolar.camera import Camera
from epipolar.config import PRESETS, AnalyzeOptions, DiagnosisOptions
from epipolar.errors import (
    BackendError,
    CalibrationError,
    EpipolarError,
    ImageError,
    InputError,
    OptionError,
)
from epipolar.estimation.correction import correct_matches
from epipolar.estimation.estimators import (
    FundamentalEstimate,
    PoseEstimate,
    estimate_fundamental,
    estimate_pose,
)
from epipolar.estimation.fits import fit_essential, fit_fundamental, fit_homography
from epipolar.io.calibration import load_camera
from epipolar.results import Diagnosis, Matches, ModelFit, Pose, Reason, TwoViewResult
from epipolar.twoview import analyze

try:
    __version__ = _metadata.version("epipolar")
except _metadata.PackageNotFoundError:  # running from a source tree that was never installed
    __version__ = "0.0.0+unknown"

__all__ = [
    "PRESETS",
    "AnalyzeOptions",
    "BackendError",
    "CalibrationError",
    "Camera",
    "Diagnosis",
    "DiagnosisOptions",
    "EpipolarError",
    "FundamentalEstimate",
    "ImageError",
    "InputError",
    "Matches",
    "ModelFit",
    "OptionError",
    "Pose",
    "PoseEstimate",
    "Reason",
    "TwoViewResult",
    "analyze",
    "correct_matches",
    "estimate_fundamental",
    "estimate_pose",
    "fit_essential",
    "fit_fundamental",
    "fit_homography",
    "load_camera",
]
