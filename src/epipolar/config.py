"""Frozen option records, their validation and named presets.

Each field's range is declared next to it (``validation.ranged``) and checked by
``validation.validate``; a field declared without a range takes any number >= 0 in DiagnosisOptions.
Unknown option names raise (PoseLib silently ignores them; we don't), with a suggestion when the name
is close to a real one. Every default is documented where it is declared.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, fields, replace
from typing import Any

from epipolar.errors import OptionError
from epipolar.features import DETECTORS
from epipolar.validation import MAX_SEED, ranged, unknown_option, validate

__all__ = ["MAX_SEED", "PRESETS", "AnalyzeOptions", "DiagnosisOptions", "make_options"]


def _backends() -> dict:
    # Imported when first needed: the estimation package reads these options' records itself.
    from epipolar.estimation.backends import BACKENDS

    return BACKENDS


SHARE = "a share in [0, 1]"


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
    min_inlier_ratio: float = ranged(0.15, 0.0, 1.0, what=SHARE)
    weak_inlier_ratio: float = ranged(0.25, 0.0, 1.0, what=SHARE)
    #: With texture (``20 * min_inliers`` keypoints per image) and failed evidence gates, fewer
    #: matches than this share of the keypoints means matching failed (label "matching_failed"),
    #: not the overlap: Lowe's ratio test keeps about a fifth to a half of the keypoints of
    #: overlapping views (Lowe 2004, fig. 11) and rejects nearly all on repeated structure.
    min_match_survival_share: float = ranged(0.05, 0.0, 1.0, what=SHARE)
    # --- fit quality ---
    #: Median / 90th-percentile Sampson distance of inliers above these shares of the threshold mean the
    #: residuals pile up at the threshold. Gaussian noise at the level the threshold assumes
    #: (threshold = 1.96 sigma) gives 0.32 / 0.74; noise as large as the threshold 0.44 / 0.87; a
    #: flat distribution 0.5 / 0.9.
    max_median_residual_share: float = 0.45
    max_p90_residual_share: float = 0.9
    # --- spatial support ---
    #: Grid (cells per side) for the inlier occupancy, and the minimum share of occupied cells.
    coverage_grid: int = ranged(8, 1)
    min_grid_coverage: float = ranged(0.1, 0.0, 1.0, what=SHARE)
    #: Convex hull of the inliers under this share of the image area: clustered inliers.
    min_hull_area_share: float = ranged(0.03, 0.0, 1.0, what=SHARE)
    # --- model competition ---
    #: A match whose ratio test (nearest / second-nearest descriptor distance) exceeds this is
    #: ambiguous: Lowe (2004, fig. 11) finds correct and wrong matches about equally likely there.
    #: Reported as ``ambiguous_share``; H and F compete on the other (distinctive) matches only, since
    #: ambiguous matches onto copies of repeated structure are what F's free epipole absorbs.
    ambiguous_ratio: float = ranged(0.7, 0.0, 1.0, what="a ratio in [0, 1]")
    #: H inliers / F inliers (distinctive matches) above this means a homography explains the matches
    #: (COLMAP's ``max_H_inlier_ratio = 0.8``) ...
    max_h_inlier_ratio: float = ranged(0.8, 0.0, 1.0, what=SHARE)
    #: ... unless the one-to-one distinctive F inliers more than ``off_plane_factor`` H thresholds off H (the
    #: parallax of a plane-plus-parallax scene, Irani & Anandan 1998) are at least ``min_inliers`` (as
    #: much evidence as any model needs: F's free epipole absorbs a few stray matches on a plane) or at
    #: least this share of the inliers (a second depth layer in a small match set). Set on the shared
    #: pairs (docs/benchmarks.md, docs/diagnosis.md): the planar pairs stay well under it, the rendered
    #: three-plane test scene is well over it.
    max_off_plane_share: float = ranged(0.1, 0.0, 1.0, what=SHARE)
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
    watermark_border: float = ranged(0.1, 0.0, 0.5, closed="[)", what="a share in [0, 0.5)")
    watermark_min_share: float = ranged(0.7, 0.0, 1.0, what=SHARE)
    # --- parallax and pose ---
    #: Share of triangulated inliers in front of both cameras (cheirality).
    min_in_front_share: float = ranged(0.9, 0.0, 1.0, what=SHARE)
    #: The 50th-largest triangulation angle (at most the upper quartile's rank when fewer than 200 points
    #: are triangulated) must reach this (deg); ORB-SLAM's ``minParallax = 1.0``.
    min_parallax_deg: float = 1.0
    #: A median triangulation angle above this (deg) is a viewpoint change no local descriptor matches
    #: across (Morel & Yu 2009: SIFT up to a transition tilt of about 2, i.e. 60 deg): wrong matches.
    max_median_triangulation_angle_deg: float = 60.0
    #: First-order standard deviation of the translation direction above this (deg) is a warning.
    max_translation_std_deg: float = 1.0
    #: Standard error of a camera's fx, fy, cx and cy, as a share of its focal length, assumed when
    #: the camera states none (``Camera.std_intrinsics``); the pose sd propagates it. The default is
    #: the largest of the four relative standard errors of OpenCV's own stereo-sample calibration (13
    #: views of a 9 x 6 chessboard at 640 x 480, RMS 0.18 px: 0.075-0.087 % of f, ``calibrate_camera``
    #: on ``../shared/data/calib``, tests/test_pose_uncertainty.py): a K file that says nothing of its
    #: precision is taken to be as good as a careful checkerboard calibration, no better. Two cameras
    #: that both state none share this error (``camera_metrics.intrinsics_covariance``).
    intrinsics_std_share: float = ranged(0.0009, 0.0, 0.1, what="a share in [0, 0.1]")
    # --- calibration ---
    #: E inliers / F inliers under this, less three binomial standard deviations for the F-inlier
    #: count: K does not fit (COLMAP's ``min_E_F_inlier_ratio = 0.95``).
    min_e_f_inlier_ratio: float = ranged(0.95, 0.0, 1.0, what=SHARE)
    #: ... counted on F's one-to-one inliers that keep their neighbourhood: the
    #: ``consistency_neighbours`` nearest matches in image 1 are, for at least ``min_neighbour_share``
    #: of them, among as many nearest in image 2 (LPM, Ma et al. 2019: matches onto copies of repeated
    #: structure lose their neighbours, true matches keep them; a majority is the natural cut).
    consistency_neighbours: int = ranged(8, 1)
    min_neighbour_share: float = ranged(0.5, 0.0, 1.0, what=SHARE)
    #: Focal length implied by F (Bougnoux) more than this share off K's.
    max_focal_error: float = 0.5
    #: ... and ``K2^T F K1`` further from an essential matrix than this ratio of its two largest
    #: singular values (1 for a perfect E).
    min_essential_sv_ratio: float = ranged(0.6, 0.0, 1.0, what=SHARE)
    #: Principal point further than this share of the image side from the centre (either axis) is a
    #: warning; outside the image (past 0.5) a fail. Camera makers centre the sensor on the optical
    #: axis: calibrated principal points lie within a few percent of the centre (Hartley & Zisserman
    #: 6.1 assume it at the centre); a quarter of the side away is a crop or a K for another image.
    max_principal_point_offset: float = ranged(0.25, 0.0, 1.0, what=SHARE)
    #: ``max(fx / fy, fy / fx)`` above this is a warning: sensor pixels are square, and the common
    #: non-square video formats (pixel aspect 0.9-1.33, anamorphic 4:3) stay under it.
    max_focal_aspect: float = 1.4
    #: A field of view (the wider of horizontal and vertical, deg) above this is a warning: K's focal
    #: is too small for the image. Rectilinear lenses stay under it up to 15 mm on a full-frame
    #: sensor (2 atan(18 / 15) = 100 deg); wider lenses are fisheyes, which need a distortion model
    #: (the shared pose sets: 40-81 deg).
    max_field_of_view_deg: float = 100.0
    #: Rank correlation of inlier residual with radius above this: uncorrected distortion.
    max_radial_correlation: float = ranged(0.3, -1.0, 1.0, what="a correlation in [-1, 1]")
    #: Points spread (median absolute deviation) under this look normalized, not pixels.
    min_point_spread_px: float = 5.0
    #: A threshold under this share of the points' spread looks normalized too.
    min_threshold_share: float = ranged(1e-4, 0.0, 1.0, what=SHARE)
    # --- matching ---
    #: Share of matches sharing their image-2 keypoint above this: repeated texture.
    max_many_to_one_share: float = ranged(0.5, 0.0, 1.0, what=SHARE)
    #: Look for a second rigid motion among the matches off the primary F (sequential fitting with
    #: re-assignment, ``diagnose.motions``). The second F is fitted and counted in a band of
    #: ``second_model_band`` thresholds (the primary keeps its own threshold, so it does not absorb
    #: the second object's matches, while the usually noisier moving object is still collected), and
    #: it is a second motion when its exclusive matches exceed what the same fit finds on the same
    #: points with their correspondences shuffled by ``second_model_significance`` Poisson standard
    #: deviations (and ``min_inliers``).
    second_model: bool = True
    second_model_band: float = 2.0
    second_model_significance: float = 3.0
    #: ... unless the second F also explains this share of the primary's inliers (within its band): then
    #: it is a copy of the primary fitted to the primary's own noise tail (heavier than the threshold
    #: assumes, e.g. keypoints on whole pixels), not another motion. Another rigid motion explains a
    #: primary inlier only by chance; a majority is no chance.
    max_second_model_overlap: float = ranged(0.5, 0.0, 1.0, what=SHARE)
    # --- prior ---
    #: Angle (deg) between the pose and an expected one above which they disagree.
    max_prior_error_deg: float = 5.0
    #: Run the checks beyond the foundation's basic ones (coverage, scores, calibration, pose
    #: uncertainty, second motion, prior); False is the cheap gate (and the timing baseline).
    extra_checks: bool = True

    def __post_init__(self) -> None:
        validate(self, default_range=(0.0, math.inf))


@dataclass(frozen=True)
class AnalyzeOptions:
    """Options of ``epipolar.analyze``.

    Attributes:
        features: detector name, a key of ``epipolar.features.DETECTORS``.
        max_features: feature budget per image.
        max_image_side: detect on a copy downscaled so its longer side is at most this (px), or
            wider than 3:2 so that it keeps the pixels of a 3:2 frame of that side (a 1241x376 KITTI
            frame is searched at 761x230, not 512x155); None keeps full resolution. Points are
            always reported in input-image pixels.
        escalate: when a check that resolution can fix fails or is near its bound, analyze again
            with twice the working side and features (``epipolar.escalation``); False keeps the
            first attempt. Only for matches analyze finds itself.
        ratio: Lowe's ratio-test bound (None disables it).
        cross_check: keep only mutual nearest neighbours.
        top_k: keep at most this many matches (best descriptor distance first) before RANSAC.
        threshold_px: inlier threshold for F, E and H in pixels of the images the features were found
            in (the working copies of ``max_image_side``; input pixels for your own matches). The
            fits record it converted to input pixels (``ModelFit.threshold_px``).
        backend: robust estimator, a key of ``epipolar.estimation.backends.BACKENDS``.
        seed, confidence, max_iterations: RANSAC settings; the same seed gives the same result.
        min_triangulation_angle_deg: triangulated points under this angle are not ``valid``.
        fit_homography: also fit H (needed for the planar / panoramic checks).
        correct_matches: triangulate after the optimal correction of the inliers
            (``epipolar.correct_matches``, Hartley & Sturm) instead of the noisy matches.
        diagnosis: thresholds of the diagnosis checks.
    """

    # Defaults chosen by benchmarks/pipeline.py (docs/benchmarks.md, "End-to-end pipeline": SIFT 2000
    # at a 512 px working side against ORB at full resolution and other sides). 512 px is enough
    # because OpenCV's SIFT doubles the image for its first octave (Lowe 2004, 3.3): it searches 1024.
    features: str = ranged("sift", choices=DETECTORS)
    max_features: int = ranged(2000, 8)
    max_image_side: int | None = ranged(512, 64)
    escalate: bool = True
    ratio: float | None = ranged(
        0.8, 0.0, 1.0, closed="(]", what="a number in (0, 1] (or None for no ratio test)"
    )
    cross_check: bool = False
    top_k: int | None = ranged(None, 8)
    threshold_px: float = ranged(1.0, 0.0, 1e4, closed="()", what="a pixel threshold > 0")
    #: ``estimation.backends.DEFAULT_BACKEND`` (tests/test_config.py keeps the two equal).
    backend: str = ranged("auto", choices=_backends)
    seed: int = ranged(0, 0, MAX_SEED)
    confidence: float = ranged(0.9999, 0.0, 1.0, closed="()", what="a probability in (0, 1)")
    #: ``estimation.backends.base.MAX_ITERATIONS`` (PoseLib's cap; the adaptive rule stops far earlier).
    max_iterations: int = ranged(100000, 1)
    min_triangulation_angle_deg: float = ranged(2.0, 0.0, 90.0, closed="[)", what="degrees in [0, 90)")
    fit_homography: bool = True
    correct_matches: bool = False
    diagnosis: DiagnosisOptions = field(default_factory=DiagnosisOptions)

    def __post_init__(self) -> None:
        validate(self)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


PRESETS: dict[str, AnalyzeOptions] = {
    "default": AnalyzeOptions(),
    # Quick look: fewer ORB features on an image downscaled to 1024 px.
    "fast": AnalyzeOptions(features="orb", max_features=2000, max_image_side=1024),
    # Best localization: SIFT on an image downscaled to 1600 px.
    "accurate": AnalyzeOptions(features="sift", max_features=8000, max_image_side=1600),
    # ALIKED + LightGlue (the `learned` extra) at LightGlue's ALIKED budget (2048 keypoints) on the
    # 1024 px copy of the pose benchmarks: of the learned matchers the one that measured best on every
    # shared pose set, ScanNet above all (docs/benchmarks.md, "Session 8"); features="xfeat" is faster.
    "learned": AnalyzeOptions(features="aliked", max_features=2048, max_image_side=1024),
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
        if preset not in PRESETS:
            raise OptionError(f"preset: expected one of {', '.join(sorted(PRESETS))}, got {preset!r}")
        options = PRESETS[preset]
    base = options or AnalyzeOptions()
    top = {f.name for f in fields(AnalyzeOptions)} - {"diagnosis"}
    diag = {f.name for f in fields(DiagnosisOptions)}
    unknown = [k for k in overrides if k not in top | diag]
    if unknown:
        raise unknown_option(unknown[0], top | diag)
    diagnosis = replace(base.diagnosis, **{k: v for k, v in overrides.items() if k in diag})
    options = replace(base, diagnosis=diagnosis, **{k: v for k, v in overrides.items() if k in top})
    if DETECTORS[options.features].learned is not None:  # fail before any image is read
        from epipolar.learned import require

        require(f"features={options.features!r}")
    return options
