"""Frozen option records, their validation and named presets.

Unknown option names raise (PoseLib silently ignores them; we don't), with a suggestion when the name
is close to a real one. Every default is documented where it is declared.
"""

from __future__ import annotations

import difflib
import math
import numbers
from dataclasses import asdict, dataclass, field, fields, replace
from typing import Any

import numpy as np

from epipolar.backends import BACKENDS, DEFAULT_BACKEND
from epipolar.errors import OptionError
from epipolar.features import DETECTORS


def _choice(name: str, value: Any, registry: dict) -> None:
    if value not in registry:
        raise OptionError(f"{name}: expected one of {', '.join(sorted(registry))}, got {value!r}")


def _integer(record: Any, name: str, minimum: int, maximum: int | None = None) -> None:
    """Check an integer field (numpy integers welcome, bool not) and store it as a plain int."""
    value = getattr(record, name)
    bad = isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral)
    if bad or value < minimum or (maximum is not None and value > maximum):
        expected = f">= {minimum}" if maximum is None else f"in [{minimum}, {maximum}]"
        raise OptionError(f"{name}: expected an integer {expected}, got {value!r}")
    object.__setattr__(record, name, int(value))


#: Largest seed: OpenCV's RNG and PoseLib take a 32-bit C int.
MAX_SEED = 2**31 - 1


def _real(
    record: Any, name: str, low: float, high: float, closed_low: bool, closed_high: bool, what: str
) -> None:
    """Check a finite number in a range (numpy floats welcome, bool not) and store it as a float."""
    value = getattr(record, name)
    ok = not isinstance(value, (bool, np.bool_)) and isinstance(value, numbers.Real) and math.isfinite(value)
    if ok:
        ok = (value >= low if closed_low else value > low) and (
            value <= high if closed_high else value < high
        )
    if not ok:
        raise OptionError(f"{name}: expected {what}, got {value!r}")
    object.__setattr__(record, name, float(value))


@dataclass(frozen=True)
class DiagnosisOptions:
    """Thresholds of the diagnosis checks; docs/diagnosis.md lists each check, its default and source."""

    # --- evidence ---
    #: Fewer matches than this make any model impossible (the 8-point minimum).
    min_matches: int = 8
    #: Fewer inliers than this are no evidence at all: F has 7 degrees of freedom and fits a handful of
    #: random matches exactly (COLMAP's two-view ``min_num_inliers = 15``).
    min_inliers: int = 15
    #: Fewer inliers than this make the geometry flaky (a weak verdict).
    weak_inliers: int = 50
    #: Inlier ratio under this is a fail (no overlap), under ``weak_inlier_ratio`` a warning
    #: (COLMAP's RANSAC ``min_inlier_ratio = 0.25``).
    min_inlier_ratio: float = 0.15
    weak_inlier_ratio: float = 0.25
    # --- fit quality ---
    #: Median / 90th-percentile Sampson distance of inliers above these shares of the threshold mean the
    #: residuals pile up at the threshold. Gaussian noise at the level the threshold assumes
    #: (threshold = 1.96 sigma) gives 0.32 / 0.74; noise as large as the threshold 0.44 / 0.87; a
    #: flat distribution 0.5 / 0.9.
    max_median_residual_share: float = 0.45
    max_p90_residual_share: float = 0.9
    # --- spatial support ---
    #: Grid (cells per side) for the inlier occupancy, and the minimum share of occupied cells.
    coverage_grid: int = 8
    min_grid_coverage: float = 0.1
    #: Convex hull of the inliers under this share of the image area: clustered inliers.
    min_hull_area_share: float = 0.03
    # --- model competition ---
    #: H inliers / F inliers above this means a homography explains the matches
    #: (COLMAP's ``max_H_inlier_ratio = 0.8``) ...
    max_h_inlier_ratio: float = 0.8
    #: ... unless the one-to-one primary inliers more than ``off_plane_factor`` H thresholds off H (the
    #: parallax of a plane-plus-parallax scene, Irani & Anandan 1998) are at least ``min_inliers`` (as
    #: much evidence as any model needs: F's free epipole absorbs a few stray matches on a plane) or at
    #: least this share of the inliers (a second depth layer in a small match set). Set on the shared
    #: pairs (docs/benchmarks.md): planar pairs 0-5.4 % (SIFT at 512 px), up to 7 % (ORB at full
    #: resolution); the rendered three-plane test scene 18.7 %.
    max_off_plane_share: float = 0.1
    off_plane_factor: float = 3.0
    #: (ORB-SLAM's score ratio ``S_H / (S_H + S_F)`` is reported as a metric, not a gate: its 0.40-0.45
    #: bound assumes ORB-SLAM's two-image transfer scores.)
    #: ``s1 / s3 - 1`` of ``K2^-1 H K1`` under this means a rotation-only camera (about the parallax
    #: in radians, so 0.035 is two degrees).
    max_rotation_homography_deviation: float = 0.035
    # --- motion ---
    #: Median displacement of matches under this (px) means the two images are the same view.
    min_median_flow_px: float = 0.5
    #: Matches moving less than this (px) are stationary (COLMAP's ``stationary_matches_max_error = 4``).
    stationary_max_px: float = 4.0
    #: Border band (share of each side) and stationary share of its matches that make a watermark
    #: (COLMAP's ``watermark_border_size = 0.1``, ``watermark_min_inlier_ratio = 0.7``).
    watermark_border: float = 0.1
    watermark_min_share: float = 0.7
    # --- parallax and pose ---
    #: Share of triangulated inliers in front of both cameras (cheirality).
    min_in_front_share: float = 0.9
    #: The 50th-largest triangulation angle (at most the upper quartile's rank when fewer than 200 points
    #: are triangulated) must reach this (deg); ORB-SLAM's ``minParallax = 1.0``.
    min_parallax_deg: float = 1.0
    #: A median triangulation angle above this (deg) is a viewpoint change no local descriptor matches
    #: across (Morel & Yu 2009: SIFT up to a transition tilt of about 2, i.e. 60 deg): wrong matches.
    max_median_triangulation_angle_deg: float = 60.0
    #: First-order standard deviation of the translation direction above this (deg) is a warning.
    max_translation_std_deg: float = 1.0
    # --- calibration ---
    #: E inliers / F inliers under this, less three binomial standard deviations for the F-inlier
    #: count: K does not fit (COLMAP's ``min_E_F_inlier_ratio = 0.95``).
    min_e_f_inlier_ratio: float = 0.95
    #: Focal length implied by F (Bougnoux) more than this share off K's.
    max_focal_error: float = 0.5
    #: ... and ``K2^T F K1`` further from an essential matrix than this ratio of its two largest
    #: singular values (1 for a perfect E).
    min_essential_sv_ratio: float = 0.6
    #: Rank correlation of inlier residual with radius above this: uncorrected distortion.
    max_radial_correlation: float = 0.3
    #: Points spread (median absolute deviation) under this look normalized, not pixels.
    min_point_spread_px: float = 5.0
    #: A threshold under this share of the points' spread looks normalized too.
    min_threshold_share: float = 1e-4
    # --- matching ---
    #: Share of matches sharing their image-2 keypoint above this: repeated texture.
    max_many_to_one_share: float = 0.5
    #: Fit a second F on the outliers; it is a second motion when it keeps at least ``weak_inliers``
    #: and this share of the primary inliers.
    second_model: bool = True
    min_second_model_share: float = 0.5
    #: Only matches more than this many thresholds off the primary model feed the second fit.
    second_model_factor: float = 4.0
    # --- prior ---
    #: Angle (deg) between the pose and an expected one above which they disagree.
    max_prior_error_deg: float = 5.0
    #: Run the checks beyond the foundation's basic ones (coverage, scores, calibration, pose
    #: uncertainty, second motion, prior); False is the cheap gate (and the timing baseline).
    extra_checks: bool = True

    def __post_init__(self) -> None:
        shares = (
            "min_inlier_ratio",
            "weak_inlier_ratio",
            "max_h_inlier_ratio",
            "max_off_plane_share",
            "min_in_front_share",
            "min_grid_coverage",
            "min_hull_area_share",
            "watermark_min_share",
            "min_e_f_inlier_ratio",
            "min_essential_sv_ratio",
            "max_many_to_one_share",
            "min_second_model_share",
            "min_threshold_share",
        )
        for f in fields(self):
            if f.type in ("bool", bool):
                value = getattr(self, f.name)
                if not isinstance(value, (bool, np.bool_)):
                    raise OptionError(f"{f.name}: expected True or False, got {value!r}")
                object.__setattr__(self, f.name, bool(value))
            elif f.type in ("int", int):
                _integer(self, f.name, minimum=1 if f.name == "coverage_grid" else 0)
            elif f.name in shares:
                _real(self, f.name, 0.0, 1.0, True, True, "a share in [0, 1]")
            elif f.name == "watermark_border":
                _real(self, f.name, 0.0, 0.5, True, False, "a share in [0, 0.5)")
            elif f.name == "max_radial_correlation":
                _real(self, f.name, -1.0, 1.0, True, True, "a correlation in [-1, 1]")
            else:
                _real(self, f.name, 0.0, math.inf, True, False, "a number >= 0")


@dataclass(frozen=True)
class AnalyzeOptions:
    """Options of ``epipolar.analyze``.

    Attributes:
        features: detector name, a key of ``epipolar.features.DETECTORS``.
        max_features: feature budget per image.
        max_image_side: detect on a copy downscaled so its longer side is at most this (px);
            None keeps full resolution. Points are always reported in input-image pixels.
        ratio: Lowe's ratio-test bound (None disables it).
        cross_check: keep only mutual nearest neighbours.
        top_k: keep at most this many matches (best descriptor distance first) before RANSAC.
        threshold_px: inlier threshold, px of the input images, for F, E and H.
        backend: robust estimator, a key of ``epipolar.backends.BACKENDS``.
        seed, confidence, max_iterations: RANSAC settings; the same seed gives the same result.
        min_triangulation_angle_deg: triangulated points under this angle are not ``valid``.
        fit_homography: also fit H (needed for the planar / panoramic checks).
        diagnosis: thresholds of the diagnosis checks.
    """

    # Defaults chosen by benchmarks/pose.py (pipeline table): SIFT 2000 on a copy whose longer side
    # is 512 px reached AUC@5 95.5 on fountain and 92.7 on KITTI at 0.96x / 1.34x the guide's time;
    # ORB 4000 at full resolution reached 76.6 / 91.1 at 1.5x / 1.9x the cost of SIFT. OpenCV's SIFT
    # doubles the image for its first octave, so 512 px is searched at 1024; a 640 px side gained
    # < 2.5 AUC@5 for 1.5x the time, 448 px lost 4-6 on fountain.
    features: str = "sift"
    max_features: int = 2000
    max_image_side: int | None = 512
    ratio: float | None = 0.8
    cross_check: bool = False
    top_k: int | None = None
    threshold_px: float = 1.0
    backend: str = DEFAULT_BACKEND
    seed: int = 0
    confidence: float = 0.9999
    max_iterations: int = 10000
    min_triangulation_angle_deg: float = 2.0
    fit_homography: bool = True
    diagnosis: DiagnosisOptions = field(default_factory=DiagnosisOptions)

    def __post_init__(self) -> None:
        _choice("features", self.features, DETECTORS)
        _choice("backend", self.backend, BACKENDS)
        _integer(self, "max_features", minimum=8)
        _integer(self, "max_iterations", minimum=1)
        _integer(self, "seed", minimum=0, maximum=MAX_SEED)
        if self.max_image_side is not None:
            _integer(self, "max_image_side", minimum=64)
        if self.top_k is not None:
            _integer(self, "top_k", minimum=8)
        if self.ratio is not None:
            _real(self, "ratio", 0.0, 1.0, False, True, "a number in (0, 1] (or None for no ratio test)")
        _real(self, "threshold_px", 0.0, 1e4, False, False, "a pixel threshold > 0")
        _real(self, "confidence", 0.0, 1.0, False, False, "a probability in (0, 1)")
        _real(self, "min_triangulation_angle_deg", 0.0, 90.0, True, False, "degrees in [0, 90)")
        for name in ("cross_check", "fit_homography"):
            if not isinstance(getattr(self, name), (bool, np.bool_)):
                raise OptionError(f"{name}: expected True or False, got {getattr(self, name)!r}")
            object.__setattr__(self, name, bool(getattr(self, name)))
        if not isinstance(self.diagnosis, DiagnosisOptions):
            raise OptionError(f"diagnosis: expected DiagnosisOptions, got {type(self.diagnosis).__name__}")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


PRESETS: dict[str, AnalyzeOptions] = {
    "default": AnalyzeOptions(),
    # Quick look: fewer ORB features on an image downscaled to 1024 px.
    "fast": AnalyzeOptions(features="orb", max_features=2000, max_image_side=1024),
    # Best localization: SIFT on an image downscaled to 1600 px.
    "accurate": AnalyzeOptions(features="sift", max_features=8000, max_image_side=1600),
    # XFeat + LighterGlue (the `learned` extra) at the budget and resolution its authors evaluate
    # (4096 keypoints, VGA-to-1024 px images; Potje et al. 2024, sec. 4); see docs/benchmarks.md.
    "learned": AnalyzeOptions(features="xfeat", max_features=4096, max_image_side=1024),
}


def make_options(
    options: AnalyzeOptions | None = None, preset: str | None = None, **overrides: Any
) -> AnalyzeOptions:
    """Build AnalyzeOptions from a base (an object or a preset name) and keyword overrides.

    Keyword names are fields of AnalyzeOptions or of DiagnosisOptions; any other name raises
    OptionError with the closest valid names.
    """
    if options is not None and preset is not None:
        raise OptionError("options, preset: give one or the other, not both")
    if preset is not None:
        _choice("preset", preset, PRESETS)
        options = PRESETS[preset]
    base = options or AnalyzeOptions()
    top = {f.name for f in fields(AnalyzeOptions)} - {"diagnosis"}
    diag = {f.name for f in fields(DiagnosisOptions)}
    unknown = [k for k in overrides if k not in top | diag]
    if unknown:
        name = unknown[0]
        close = difflib.get_close_matches(name, sorted(top | diag), n=3)
        hint = f"; did you mean {', '.join(close)}?" if close else ""
        raise OptionError(f"{name}: unknown option{hint}")
    diagnosis = replace(base.diagnosis, **{k: v for k, v in overrides.items() if k in diag})
    options = replace(base, diagnosis=diagnosis, **{k: v for k, v in overrides.items() if k in top})
    if DETECTORS[options.features].learned is not None:  # fail before any image is read
        from epipolar.learned import require

        require(f"features={options.features!r}")
    return options
