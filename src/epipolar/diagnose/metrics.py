"""The named numbers behind the checks, computed once from what earlier steps stored.

Counts are over distinct correspondences: a repeated match (user input, or two keypoints at one spot)
would otherwise let a handful of random pairs pass the inlier gates. Every value is JSON-ready (None
where it cannot be computed).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import cv2
import numpy as np

from epipolar.camera import Camera
from epipolar.config import DiagnosisOptions
from epipolar.features import first_occurrences
from epipolar.geometry import fundamental_from_essential, rotation_from_axis_angle, skew, to_homogeneous
from epipolar.results import Matches, ModelFit, Pose

#: ORB-SLAM's model-selection scores (Mur-Artal et al. 2015, sec. IV): chi-square 95 % cut-offs for one
#: (F) and two (H) degrees of freedom, and the same per-point reward for both models.
CHI2_F = 3.841
CHI2_H = 5.991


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


def distinct_mask(matches: Matches) -> np.ndarray:
    """(N,) bool, True on the first row of each distinct correspondence."""
    mask = np.zeros(len(matches), dtype=bool)
    mask[first_occurrences(matches.pts1, matches.pts2)] = True
    return mask


def basic_metrics(inp: Inputs, distinct: np.ndarray) -> dict:
    """Counts, inlier ratio, residual percentiles, H-vs-F ratio, cheirality, parallax, flow."""
    matches, models, pose, primary = inp.matches, inp.models, inp.pose, inp.primary
    num_distinct = int(np.count_nonzero(distinct))
    num_inliers = 0 if primary is None else int(np.count_nonzero(primary.inliers & distinct))
    flow = np.linalg.norm((matches.pts2 - matches.pts1)[distinct], axis=1)
    m: dict = {
        "num_keypoints1": matches.counts.get("keypoints1"),
        "num_keypoints2": matches.counts.get("keypoints2"),
        "num_matches": num_distinct,
        "num_duplicate_matches": len(matches) - num_distinct,
        "model": None if primary is None else primary.kind,
        "num_inliers": num_inliers,
        "inlier_ratio": num_inliers / num_distinct if num_distinct else 0.0,
        "median_sampson_px": None,
        "p90_sampson_px": None,
        "num_inliers_F": _count(models.get("F"), distinct),
        "num_inliers_E": _count(models.get("E"), distinct),
        "num_inliers_H": _count(models.get("H"), distinct),
        "h_inlier_ratio": None,
        "in_front_share": None,
        "median_triangulation_angle_deg": None,
        "parallax_deg": None,
        "median_flow_px": float(np.median(flow)) if num_distinct else None,
    }
    if num_inliers:
        residuals = primary.residuals[primary.inliers & distinct]
        m["median_sampson_px"] = float(np.median(residuals))
        m["p90_sampson_px"] = float(np.percentile(residuals, 90))
        if m["num_inliers_H"] is not None:
            m["h_inlier_ratio"] = m["num_inliers_H"] / num_inliers
    if pose is not None and len(pose.in_front):
        # A point whose rays meet at less than the angle the inlier threshold subtends has its depth
        # sign set by noise (far points, or near the epipole in forward motion): cheirality counts the rest.
        floor = 0.0
        if inp.calibrated and primary is not None:
            focal = min(float(np.mean(np.diag(np.asarray(c.K))[:2])) for c in (inp.camera1, inp.camera2))
            floor = float(np.degrees(primary.threshold_px / focal))
        decided = pose.angles_deg >= floor
        m["in_front_share"] = (
            float(np.mean(pose.in_front[decided]))
            if decided.any()
            else pose.num_in_front / len(pose.in_front)
        )
        if pose.num_in_front:
            angles = np.sort(pose.angles_deg[pose.in_front])[::-1]
            m["median_triangulation_angle_deg"] = float(np.median(angles))
            # ORB-SLAM's initializer (Initializer::CheckRT) takes the 50th-largest parallax of the
            # points in front: a few dozen well-triangulated points fix the translation direction.
            m["parallax_deg"] = float(angles[min(50, angles.size - 1)])
    return m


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


def off_plane_metrics(inp: Inputs, distinct: np.ndarray, opts: DiagnosisOptions) -> dict:
    """Primary-model inliers that H misses by far: the parallax a plane (or a rotation) cannot explain."""
    primary, H = inp.primary, inp.models.get("H")
    out = {"off_plane_inliers": None, "off_plane_share": None}
    if primary is None or H is None or not primary.ok or not H.ok:
        return out
    inliers = primary.inliers & distinct
    off = inliers & (H.residuals > opts.off_plane_factor * H.threshold_px)
    out["off_plane_inliers"] = int(np.count_nonzero(off))
    n = int(np.count_nonzero(inliers))
    out["off_plane_share"] = out["off_plane_inliers"] / n if n else None
    return out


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
    if size is None:
        lo, hi = pts.min(axis=0), pts.max(axis=0)
    else:
        lo, hi = np.zeros(2), np.asarray(size, dtype=np.float64)
    extent = np.maximum(hi - lo, 1e-9)
    cells = np.clip(((pts - lo) / extent * grid).astype(np.int64), 0, grid - 1)
    occupancy = len(np.unique(cells[:, 0] * grid + cells[:, 1])) / grid**2
    hull = cv2.convexHull(pts.astype(np.float32))
    return occupancy, float(cv2.contourArea(hull)) / float(extent[0] * extent[1])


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
    out = {"stationary_share": None, "border_matches": 0, "border_stationary_share": None}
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
    return out


def matching_metrics(inp: Inputs, distinct: np.ndarray) -> dict:
    """Many-to-one share (several matches onto one keypoint of image 2) and ambiguous ratio-test share."""
    m = inp.matches
    out = {"many_to_one_share": None, "ambiguous_share": None}
    n = int(np.count_nonzero(distinct))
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
        out["ambiguous_share"] = float(np.mean(ratios[np.isfinite(ratios)] > 0.7))
    return out


def undistorted_pixels(inp: Inputs, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Undistorted pixels of the given rows in each camera's skew-free pinhole (as E was scored)."""
    out = []
    for cam, pts in ((inp.camera1, inp.matches.pts1), (inp.camera2, inp.matches.pts2)):
        K = _skew_free(cam)
        out.append(to_homogeneous(cam.normalize(pts[rows])) @ K[:2].T)
    return out[0], out[1]


def _skew_free(cam: Camera) -> np.ndarray:
    K = np.array(cam.K, dtype=np.float64)
    K[0, 1] = 0.0
    return K


def _signed_sampson(F: np.ndarray, x1: np.ndarray, x2: np.ndarray) -> np.ndarray:
    Fx1 = x1 @ F.T
    Ftx2 = x2 @ F
    den = np.sqrt(Fx1[:, 0] ** 2 + Fx1[:, 1] ** 2 + Ftx2[:, 0] ** 2 + Ftx2[:, 1] ** 2)
    return np.sum(x2 * Fx1, axis=1) / np.maximum(den, 1e-300)


def pose_uncertainty(inp: Inputs, distinct: np.ndarray) -> dict:
    """First-order standard deviations (deg) of the rotation and translation direction.

    Covariance ``sigma^2 (J^T J)^-1`` of the five pose parameters (a rotation increment and two
    tangent directions of t) from the Jacobian of the signed Sampson distances (px) of the E
    inliers, with sigma their RMS (Hartley & Zisserman 5.2, result 5.10). It grows as parallax,
    inlier count or their spread shrink, which is what makes a translation direction untrustworthy.
    """
    out = {"rotation_std_deg": None, "translation_std_deg": None}
    pose, fit = inp.pose, inp.models.get("E")
    if not inp.calibrated or pose is None or fit is None or not fit.ok:
        return out
    rows = np.flatnonzero(fit.inliers & distinct)
    if rows.size < 8:
        return out
    x1, x2 = (to_homogeneous(p) for p in undistorted_pixels(inp, rows))
    K1, K2 = _skew_free(inp.camera1), _skew_free(inp.camera2)
    R0, t0 = np.asarray(pose.R), np.asarray(pose.t) / np.linalg.norm(pose.t)
    b1 = np.cross(t0, [1.0, 0, 0] if abs(t0[0]) < 0.9 else [0, 1.0, 0])
    b1 /= np.linalg.norm(b1)
    b2 = np.cross(t0, b1)

    def residuals(p: np.ndarray) -> np.ndarray:
        R = rotation_from_axis_angle(p[:3]) @ R0
        t = t0 + p[3] * b1 + p[4] * b2
        E = skew(t / np.linalg.norm(t)) @ R
        return _signed_sampson(fundamental_from_essential(E, K1, K2), x1, x2)

    r0 = residuals(np.zeros(5))
    h = 1e-6
    J = np.stack([(residuals(h * np.eye(5)[k]) - r0) / h for k in range(5)], axis=1)
    sigma2 = float(np.sum(r0**2) / max(rows.size - 5, 1))
    try:
        cov = sigma2 * np.linalg.inv(J.T @ J)
    except np.linalg.LinAlgError:
        return {"rotation_std_deg": 180.0, "translation_std_deg": 180.0}
    std = lambda block: float(np.degrees(np.sqrt(max(np.linalg.eigvalsh(block).max(), 0.0))))  # noqa: E731
    out["rotation_std_deg"] = min(std(cov[:3, :3]), 180.0)
    out["translation_std_deg"] = min(std(cov[3:, 3:]), 180.0)
    return out


def calibration_metrics(inp: Inputs, distinct: np.ndarray) -> dict:
    """E-vs-F inliers, focal lengths implied by F, radial pattern of residuals, coordinate scale."""
    out = {
        "e_f_inlier_ratio": None,
        "focal_from_F1": None,
        "focal_from_F2": None,
        "focal_error": None,
        "essential_sv_ratio": None,
        "radial_residual_correlation": None,
        "point_spread_px": None,
    }
    m = inp.matches
    if int(np.count_nonzero(distinct)):
        pts = np.vstack([m.pts1[distinct], m.pts2[distinct]])
        out["point_spread_px"] = float(np.median(np.abs(pts - np.median(pts, axis=0))))
    F, E = inp.models.get("F"), inp.models.get("E")
    if E is not None and F is not None and F.ok:
        nf = int(np.count_nonzero(F.inliers & distinct))
        out["e_f_inlier_ratio"] = int(np.count_nonzero(E.inliers & distinct)) / nf if nf else None
    if inp.calibrated and F is not None and F.ok:
        out.update(_focal_check(inp, F))
    primary = inp.primary
    if primary is not None and primary.ok:
        # Residuals of the primary model on the looser F inliers: a rigid E cannot bend with the lens, so
        # undistorted-by-mistake points show growing E residuals towards the border that F partly absorbs.
        support = F.inliers if (F is not None and F.ok and primary is not F) else primary.inliers
        keep = support & distinct & np.isfinite(primary.residuals)
        if np.count_nonzero(keep) >= 20:
            centre = (
                np.asarray(inp.camera1.K)[:2, 2]
                if inp.camera1 is not None
                else (np.asarray(inp.size1) / 2 if inp.size1 else np.median(m.pts1[keep], axis=0))
            )
            radius = np.linalg.norm(m.pts1[keep] - centre, axis=1)
            out["radial_residual_correlation"] = _spearman(radius, primary.residuals[keep])
    return out


def _focal_check(inp: Inputs, F: ModelFit) -> dict:
    """Bougnoux's focal lengths from F with the cameras' principal points (PoseLib's implementation).

    F was fitted on the input pixels, so a distorted lens or a wrong K both show up as a mismatch.
    """
    import poselib

    out = {}
    K1, K2 = np.asarray(inp.camera1.K), np.asarray(inp.camera2.K)
    try:
        c1, c2 = poselib.focals_from_fundamental(
            np.asarray(F.matrix), K1[:2, 2].reshape(2, 1), K2[:2, 2].reshape(2, 1)
        )
        f1, f2 = float(c1.focal()), float(c2.focal())
    except Exception:  # noqa: BLE001 - PoseLib raises plain RuntimeErrors on degenerate F
        return out
    if not (np.isfinite(f1) and np.isfinite(f2)) or f1 <= 0 or f2 <= 0:
        return out
    # Bougnoux's formula is unstable when the optical axes are (nearly) coplanar (Sturm 2001), the
    # usual case of cameras looking at one object or driving forward; there K2^T F K1 stays an
    # essential matrix for any focal. Its singular values say whether K can be right at all.
    s = np.linalg.svd(K2.T @ np.asarray(F.matrix) @ K1, compute_uv=False)
    out["essential_sv_ratio"] = float(s[1] / s[0]) if s[0] > 0 else None
    k1, k2 = 0.5 * (K1[0, 0] + K1[1, 1]), 0.5 * (K2[0, 0] + K2[1, 1])
    out["focal_from_F1"], out["focal_from_F2"] = f1, f2
    out["focal_error"] = float(max(abs(np.log(f1 / k1)), abs(np.log(f2 / k2))))
    return out


def _spearman(a: np.ndarray, b: np.ndarray) -> float | None:
    ra = np.argsort(np.argsort(a)).astype(np.float64)
    rb = np.argsort(np.argsort(b)).astype(np.float64)
    if ra.std() == 0 or rb.std() == 0:
        return None
    return float(np.corrcoef(ra, rb)[0, 1])


def prior_metrics(inp: Inputs) -> dict:
    """Angles (deg) between the estimated pose and the expected one, and its inverse (images swapped)."""
    from epipolar.geometry import rotation_error_deg, translation_error_deg

    out = {
        "prior_rotation_error_deg": None,
        "prior_translation_error_deg": None,
        "prior_swapped_error_deg": None,
    }
    if inp.expected_pose is None or inp.pose is None:
        return out
    R0, t0 = inp.expected_pose
    R, t = np.asarray(inp.pose.R), np.asarray(inp.pose.t)
    out["prior_rotation_error_deg"] = rotation_error_deg(R, R0)
    # The translation sign is fixed by cheirality, so a flipped direction is information here.
    out["prior_translation_error_deg"] = translation_error_deg(t, t0, up_to_sign=False)
    # Swapped images estimate the inverse motion: R0^T, -R0^T t0.
    swapped = max(rotation_error_deg(R, R0.T), translation_error_deg(t, -R0.T @ t0, up_to_sign=False))
    out["prior_swapped_error_deg"] = swapped
    return out


def compute_metrics(inp: Inputs, opts: DiagnosisOptions) -> dict:
    """Every metric the checks read; the extra families only when ``opts.extra_checks``."""
    distinct = distinct_mask(inp.matches)
    metrics = basic_metrics(inp, distinct)
    metrics.update(off_plane_metrics(inp, distinct, opts))
    if opts.extra_checks:
        metrics.update(model_scores(inp, distinct))
        metrics["rotation_homography_deviation"] = rotation_homography_deviation(inp)
        metrics.update(spatial_metrics(inp, distinct, opts))
        metrics.update(motion_metrics(inp, distinct, opts))
        metrics.update(matching_metrics(inp, distinct))
        metrics.update(pose_uncertainty(inp, distinct))
        metrics.update(calibration_metrics(inp, distinct))
        metrics.update(prior_metrics(inp))
    return metrics
