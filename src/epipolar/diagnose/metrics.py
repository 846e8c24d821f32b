"""The named numbers behind the checks, computed once from what earlier steps stored.

Counts are over distinct correspondences: a repeated match (user input, or two keypoints at one spot)
would otherwise let a handful of random pairs pass the inlier gates. Every value is JSON-ready (None
where it cannot be computed).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from functools import cached_property

import cv2
import numpy as np

from epipolar.camera import Camera
from epipolar.config import DiagnosisOptions
from epipolar.estimation.pose_recovery import depth_sign_floor_deg
from epipolar.features import first_occurrences
from epipolar.results import Matches, ModelFit, Pose

#: ORB-SLAM's model-selection scores (Mur-Artal et al. 2015, sec. IV): chi-square 95 % cut-offs for one
#: (F) and two (H) degrees of freedom, and the same per-point reward for both models.
CHI2_F = 3.841
CHI2_H = 5.991
#: ORB-SLAM's rank of the parallax angle (Initializer::CheckRT: the 50th-largest, 0-based index 50).
PARALLAX_RANK = 50


@dataclass(frozen=True)
class Inputs:
    """Everything the checks may read besides the options.

    Attributes:
        matches, models, pose: as ``analyze`` stored them.
        camera1, camera2: the cameras (None when uncalibrated).
        size1, size2: (width, height) of the images (None: the points' bounding box stands in).
        expected_pose: prior ``cam2_from_cam1`` (R (3, 3), t (3,)), or None.
    """

    matches: Matches
    models: Mapping[str, ModelFit]
    pose: Pose | None
    camera1: Camera | None = None
    camera2: Camera | None = None
    size1: tuple[int, int] | None = None
    size2: tuple[int, int] | None = None
    expected_pose: tuple[np.ndarray, np.ndarray] | None = None

    @property
    def calibrated(self) -> bool:
        return self.camera1 is not None and self.camera2 is not None

    @property
    def primary(self) -> ModelFit | None:
        return self.models.get("E") or self.models.get("F")

    @cached_property
    def distinct(self) -> np.ndarray:
        """(N,) bool, ``distinct_mask`` of the matches: computed once for all the checks (read-only,
        as they share it)."""
        return _readonly(distinct_mask(self.matches))

    @cached_property
    def undistorted(self) -> tuple[np.ndarray, np.ndarray]:
        """(N, 2) each, every match undistorted into its camera's skew-free pinhole (as E was
        scored, ``estimation.fits.undistorted``): computed once for all the checks that read them.
        Calibrated inputs only."""
        from epipolar.estimation.fits import undistorted

        return _readonly(undistorted(self.camera1, self.matches.pts1)), _readonly(
            undistorted(self.camera2, self.matches.pts2)
        )


def _readonly(array: np.ndarray) -> np.ndarray:
    array.flags.writeable = False
    return array


def distinct_mask(matches: Matches) -> np.ndarray:
    """(N,) bool, True on the first row of each distinct correspondence."""
    mask = np.zeros(len(matches), dtype=bool)
    mask[first_occurrences(matches.pts1, matches.pts2)] = True
    return mask


def basic_metrics(inp: Inputs, distinct: np.ndarray) -> dict:
    """Counts, inlier ratio, residual percentiles, cheirality, parallax, flow."""
    matches, models, pose, primary = inp.matches, inp.models, inp.pose, inp.primary
    num_distinct = int(np.count_nonzero(distinct))
    num_inliers = 0 if primary is None else int(np.count_nonzero(primary.inliers & distinct))
    flow = np.linalg.norm((matches.pts2 - matches.pts1)[distinct], axis=1)
    m: dict = {
        "num_keypoints1": matches.counts.get("keypoints1"),
        "num_keypoints2": matches.counts.get("keypoints2"),
        "num_matches": num_distinct,
        "num_duplicate_matches": len(matches) - num_distinct,
        # Working-image pixels per input pixel: thresholds are set in working pixels.
        "working_scale": float(matches.working_scale),
        "model": None if primary is None else primary.kind,
        "num_inliers": num_inliers,
        "num_inlier_points": num_inlier_points(primary, matches, distinct),
        "inlier_ratio": num_inliers / num_distinct if num_distinct else 0.0,
        "median_sampson_px": None,
        "p90_sampson_px": None,
        "num_inliers_F": _count(models.get("F"), distinct),
        "num_inliers_E": _count(models.get("E"), distinct),
        "num_inliers_H": _count(models.get("H"), distinct),
        "in_front_share": None,
        "median_triangulation_angle_deg": None,
        "parallax_deg": None,
        "median_flow_px": float(np.median(flow)) if num_distinct else None,
    }
    if num_inliers:
        residuals = primary.residuals[primary.inliers & distinct]
        m["median_sampson_px"] = float(np.median(residuals))
        m["p90_sampson_px"] = float(np.percentile(residuals, 90))
    if pose is not None and len(pose.in_front):
        # A point whose rays meet at less than the angle the inlier threshold subtends has its depth
        # sign set by noise (far points, or near the epipole in forward motion): cheirality counts the rest.
        floor = 0.0
        if inp.calibrated and primary is not None:
            floor = depth_sign_floor_deg(primary.threshold_px, inp.camera1, inp.camera2)
        decided = pose.angles_deg >= floor
        m["in_front_share"] = (
            float(np.mean(pose.in_front[decided]))
            if decided.any()
            else pose.num_in_front / len(pose.in_front)
        )
        if pose.num_in_front:
            m["median_triangulation_angle_deg"] = float(np.median(pose.angles_deg[pose.in_front]))
            m["parallax_deg"] = parallax_deg(pose)
    return m


def num_inlier_points(fit: ModelFit | None, matches: Matches, distinct: np.ndarray) -> int:
    """How many points the inliers of ``fit`` stand on: the fewer distinct positions of the two images.

    Inliers that share a point in one image constrain the model by that point once: a model through
    it explains every match onto it (matches of many image-1 keypoints onto one image-2 blob put F's
    epipole there and fit all of them exactly), and of copies matched to one window at most one is
    right. Keypoints at one spot with several orientations (SIFT) are one point.
    """
    if fit is None:
        return 0
    rows = fit.inliers & distinct
    return min(len(np.unique(pts[rows], axis=0)) for pts in (matches.pts1, matches.pts2))


def parallax_deg(pose: Pose) -> float | None:
    """ORB-SLAM's parallax: the 50th-largest triangulation angle (deg) of the points in front of both cameras.

    ORB-SLAM's initializer (Initializer::CheckRT) uses it on hundreds of matches: a few dozen
    well-triangulated points fix the translation direction, whatever the many distant ones do. With
    fewer than 200 points in front the rank is capped at the upper quartile (rank ``n / 4``), so the
    measure stays a statement about the best-triangulated points instead of falling to the smallest
    angle (a point near the epipole of forward motion has none). None when no point is in front.
    """
    angles = np.sort(pose.angles_deg[pose.in_front])[::-1]
    if not angles.size:
        return None
    rank = min(PARALLAX_RANK, angles.size // 4)
    return float(angles[rank])


def _usable(fit: ModelFit | None) -> bool:
    return fit is not None and fit.ok


def _count(fit: ModelFit | None, distinct: np.ndarray) -> int | None:
    return None if fit is None else int(np.count_nonzero(fit.inliers & distinct))


def model_scores(inp: Inputs, distinct: np.ndarray) -> dict:
    """ORB-SLAM's H-vs-F score ratio ``S_H / (S_H + S_F)`` on the stored residuals.

    Each point scores ``CHI2_H - (r / sigma)^2`` for a model when ``(r / sigma)^2`` is under the model's
    cut-off (one-dof Sampson distance for F / E, the two-dof homography Sampson distance for H); sigma is
    the noise level for which the 95 % one-dof cut-off is the inlier threshold, ``threshold / 1.96``.
    """
    primary, H = inp.primary, inp.models.get("H")
    out = {"h_score_ratio": None}
    if primary is None or H is None or not primary.ok or not H.ok:
        return out
    sigma2 = primary.threshold_px**2 / CHI2_F
    rf = primary.residuals[distinct] ** 2 / sigma2
    rh = H.residuals[distinct] ** 2 / sigma2
    s_f = float(np.sum(np.where(rf < CHI2_F, CHI2_H - rf, 0.0)))
    s_h = float(np.sum(np.where(rh < CHI2_H, CHI2_H - rh, 0.0)))
    if s_f + s_h > 0:
        out["h_score_ratio"] = s_h / (s_f + s_h)
    return out


def one_to_one_mask(matches: Matches) -> np.ndarray:
    """(N,) bool, True on matches whose keypoints (in both images) take part in no other match.

    A keypoint matched several times (repeated structure: one window matched to its copies) says at
    most one of those matches is right. Matches without keypoint indices (user input, index -1)
    count as one-to-one.
    """
    keep = np.ones(len(matches), dtype=bool)
    for side in (0, 1):
        idx = matches.indices[:, side]
        known = idx >= 0
        if known.any():
            _, inverse, counts = np.unique(idx[known], return_inverse=True, return_counts=True)
            keep[np.flatnonzero(known)[counts[inverse] > 1]] = False
    return keep


def distinctive_mask(matches: Matches, opts: DiagnosisOptions) -> np.ndarray:
    """(N,) bool, True on matches whose ratio test was not a coin toss (ratio <= ``ambiguous_ratio``).

    Matches without a ratio (the caller's own) count as distinctive.
    """
    return ~(np.asarray(matches.ratios, dtype=np.float64) > opts.ambiguous_ratio)


def plane_metrics(inp: Inputs, distinct: np.ndarray, opts: DiagnosisOptions) -> dict:
    """H against F on the distinctive matches: the share H keeps, and the parallax it cannot explain.

    F, not E, is H's competitor: E's inliers depend on K, and a wrong K must not make a plane (E stands
    in only when F is unusable). Both counts leave out the matches whose ratio test was a coin toss
    (``distinctive_mask``): on a plane with repeated structure (a facade's windows), matches onto the
    neighbouring copy lie along the direction of repetition, F's free epipole (2 dof) lines up with
    them and keeps them as inliers that H misses, so ambiguous matches favour F whatever the scene.
    Calibrated pairs (E fitted) count every match: there the plane pins E's epipole. F is the
    refitted one (``estimation.neighbourhood``) without K, RANSAC's (``consensus``) with K.
    Off-plane evidence also needs one-to-one correspondences: many-to-one matches onto copies of
    repeated structure lie off H too (docs/benchmarks.md: 60-75 % of SIFT's off-H inliers on the
    planar pairs). Metrics: ``h_inlier_ratio``, ``off_plane_inliers`` (one-to-one distinctive F
    inliers more than ``off_plane_factor`` H thresholds off H), ``off_plane_share`` (of the
    distinctive F inliers), ``off_plane_hull_share`` (the convex hull of those off-plane inliers as
    a share of the image, the worse image: how much of it the parallax that fixes F's epipole
    covers), ``ambiguous_inliers`` (F inliers left out).
    """
    keys = (
        "h_inlier_ratio",
        "off_plane_inliers",
        "off_plane_share",
        "off_plane_hull_share",
        "ambiguous_inliers",
    )
    out: dict = dict.fromkeys(keys)
    rows = plane_test_rows(inp.matches, inp.models, distinct, opts)
    if rows is None:
        return out
    counted, off, ambiguous, on_plane = rows
    n = int(np.count_nonzero(counted))
    out["ambiguous_inliers"] = ambiguous
    if n:
        out["h_inlier_ratio"] = int(np.count_nonzero(on_plane)) / n
    if off is None:
        return out
    out["off_plane_inliers"] = int(np.count_nonzero(off))
    out["off_plane_share"] = out["off_plane_inliers"] / n if n else None
    out["off_plane_hull_share"] = _worse_hull_share(inp, off)
    return out


def plane_test_rows(
    matches: Matches, models: Mapping[str, ModelFit], distinct: np.ndarray, opts: DiagnosisOptions
) -> tuple[np.ndarray, np.ndarray | None, int, np.ndarray] | None:
    """The rows the planar test counts (``plane_metrics``): (N,) bool masks and a count.

    Returns ``(counted, off_plane, ambiguous, on_plane)``: H's competitor's inliers that count
    (distinct, and distinctive without K), of those the one-to-one ones more than
    ``off_plane_factor`` H thresholds off H (None unless both models were found), how many of its
    distinct inliers were left out as ambiguous, and the rows that count and that H keeps (the
    numerator of H's share: its own inliers, which may lie outside the competitor's). None when
    there is no homography or no competitor.
    """
    F, H, E = models.get("F"), models.get("H"), models.get("E")
    # With K, F only competes with H for support (RANSAC's F, as e_vs_f reads it); without K the
    # refitted F is the answer, and the question is what its epipole rests on.
    F = F.consensus if F is not None and _usable(E) else F
    primary = F if _usable(F) else (E or F)
    if primary is None or H is None:
        return None
    # With K, E's epipole is not free on a plane: H fixes the motion up to a two-fold ambiguity
    # (Longuet-Higgins 1986), so E cannot line up with wrong matches as F does; every match counts.
    keep = distinct if _usable(E) else distinct & distinctive_mask(matches, opts)
    counted = primary.inliers & keep
    ambiguous = int(np.count_nonzero(primary.inliers & distinct)) - int(np.count_nonzero(counted))
    on_plane = H.inliers & keep
    if not primary.ok or not H.ok:
        return counted, None, ambiguous, on_plane
    off = counted & one_to_one_mask(matches) & (H.residuals > opts.off_plane_factor * H.threshold_px)
    return counted, off, ambiguous, on_plane


def _worse_hull_share(inp: Inputs, rows: np.ndarray) -> float | None:
    """Convex-hull area share of the ``rows`` (bool mask) in the image where it is smaller; None
    under three rows or without the image sizes (a share of the points' own extent says nothing)."""
    if np.count_nonzero(rows) < 3 or inp.size1 is None or inp.size2 is None:
        return None
    pts = ((inp.matches.pts1, inp.size1), (inp.matches.pts2, inp.size2))
    return min(coverage(p[rows], size, 1)[1] for p, size in pts)


def rotation_homography_deviation(inp: Inputs) -> float | None:
    """How far ``K2^-1 H K1`` is from a rotation: ``s1 / s3 - 1`` of its singular values.

    A rotation-only camera gives ``H = K2 R K1^-1`` exactly (H&Z 8.4.2), so the deviation is 0 up to
    noise; a plane at distance d seen after a translation t gives about ``|t| / d``, the parallax in
    radians.
    """
    H = inp.models.get("H")
    if not inp.calibrated or H is None or not H.ok:
        return None
    M = np.linalg.inv(np.asarray(inp.camera2.K)) @ np.asarray(H.matrix) @ np.asarray(inp.camera1.K)
    s = np.linalg.svd(M, compute_uv=False)
    return float(s[0] / s[2] - 1.0) if s[2] > 0 else None


def coverage(pts: np.ndarray, size: tuple[int, int] | None, grid: int) -> tuple[float | None, float | None]:
    """(grid occupancy, convex-hull area share) of points in an image of ``size`` (width, height)."""
    if len(pts) < 3:
        return (None, None) if len(pts) == 0 else (1.0 / grid**2, 0.0)
    extent = np.maximum(np.asarray(size, dtype=np.float64) if size is not None else np.ptp(pts, axis=0), 1e-9)
    occupancy = len(np.unique(grid_cells(pts, size, grid))) / grid**2
    hull = cv2.convexHull(pts.astype(np.float32))
    return occupancy, float(cv2.contourArea(hull)) / float(extent[0] * extent[1])


def grid_cells(pts: np.ndarray, size: tuple[int, int] | None, grid: int) -> np.ndarray:
    """(N,) int cell of each (N, 2) pixel in a ``grid`` x ``grid`` partition of the image (its
    ``size`` (width, height); the points' bounding box when None)."""
    lo = np.zeros(2) if size is not None else pts.min(axis=0)
    extent = np.asarray(size, dtype=np.float64) if size is not None else np.ptp(pts, axis=0)
    cells = np.clip(((pts - lo) / np.maximum(extent, 1e-9) * grid).astype(np.int64), 0, grid - 1)
    return cells[:, 0] * grid + cells[:, 1]


def spatial_metrics(inp: Inputs, distinct: np.ndarray, opts: DiagnosisOptions) -> dict:
    primary = inp.primary
    out = {"grid_coverage1": None, "grid_coverage2": None, "hull_area_share1": None, "hull_area_share2": None}
    if primary is None or not primary.ok:
        return out
    keep = primary.inliers & distinct
    for k, (pts, size) in enumerate(((inp.matches.pts1, inp.size1), (inp.matches.pts2, inp.size2)), 1):
        out[f"grid_coverage{k}"], out[f"hull_area_share{k}"] = coverage(pts[keep], size, opts.coverage_grid)
    return out


def motion_metrics(inp: Inputs, distinct: np.ndarray, opts: DiagnosisOptions) -> dict:
    """Stationary matches, overall and in the image border (COLMAP's watermark test region)."""
    m = inp.matches
    flow = np.linalg.norm(m.pts2 - m.pts1, axis=1)[distinct]
    out = {
        "stationary_share": None,
        "border_matches": 0,
        "border_stationary_share": None,
        "interior_stationary_share": None,
    }
    if flow.size == 0:
        return out
    stationary = flow <= opts.stationary_max_px
    out["stationary_share"] = float(np.mean(stationary))
    pts = m.pts1[distinct]
    size = inp.size1 or tuple(np.max(pts, axis=0) + 1)
    b = opts.watermark_border * np.asarray(size, dtype=np.float64)
    border = np.any((pts < b) | (pts > np.asarray(size) - b), axis=1)
    out["border_matches"] = int(np.count_nonzero(border))
    if border.any():
        out["border_stationary_share"] = float(np.mean(stationary[border]))
    if (~border).any():
        out["interior_stationary_share"] = float(np.mean(stationary[~border]))
    return out


def matching_metrics(inp: Inputs, distinct: np.ndarray, opts: DiagnosisOptions) -> dict:
    """Many-to-one share (several matches onto one keypoint of image 2) and ambiguous ratio-test share."""
    m = inp.matches
    out = {"many_to_one_share": None, "ambiguous_share": None, "match_survival_share": None}
    n = int(np.count_nonzero(distinct))
    keypoints = [m.counts.get(k) for k in ("keypoints1", "keypoints2")]
    if None not in keypoints and min(keypoints) > 0:
        # Texture evidence for "matching failed" vs "no overlap": matches kept per keypoint.
        out["match_survival_share"] = n / min(keypoints)
    if n == 0:
        return out
    idx2 = m.indices[distinct, 1]
    known = idx2 >= 0
    if known.any():
        _, inverse, counts = np.unique(idx2[known], return_inverse=True, return_counts=True)
        out["many_to_one_share"] = float(np.mean(counts[inverse] > 1))
    ratios = m.ratios[distinct]
    if np.isfinite(ratios).any():
        # Lowe (2004, fig. 11): past 0.8 most matches are wrong; just under it they are a coin toss.
        out["ambiguous_share"] = float(np.mean(ratios[np.isfinite(ratios)] > opts.ambiguous_ratio))
    return out


def compute_metrics(inp: Inputs, opts: DiagnosisOptions) -> dict:
    """Every metric the checks read; the extra families only when ``opts.extra_checks``."""
    from epipolar.diagnose.camera_metrics import (
        calibration_metrics,
        intrinsics_metrics,
        pose_uncertainty,
        prior_metrics,
    )
    from epipolar.diagnose.local_consistency import e_f_consistent_metrics
    from epipolar.diagnose.plane_choice import plane_choice_metrics

    distinct = inp.distinct
    metrics = basic_metrics(inp, distinct)
    metrics.update(plane_metrics(inp, distinct, opts))
    if opts.extra_checks:
        metrics.update(model_scores(inp, distinct))
        metrics["rotation_homography_deviation"] = rotation_homography_deviation(inp)
        metrics.update(spatial_metrics(inp, distinct, opts))
        metrics.update(motion_metrics(inp, distinct, opts))
        metrics.update(matching_metrics(inp, distinct, opts))
        metrics.update(pose_uncertainty(inp, distinct, opts.coverage_grid, opts.intrinsics_std_share))
        metrics.update(calibration_metrics(inp, distinct))
        metrics.update(e_f_consistent_metrics(inp, distinct, opts))
        metrics.update(plane_choice_metrics(inp, distinct, metrics["h_inlier_ratio"], opts))
        metrics.update(intrinsics_metrics(inp))
        metrics.update(prior_metrics(inp))
    return metrics
