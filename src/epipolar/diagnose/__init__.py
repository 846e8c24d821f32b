"""Metrics, configuration label, verdict, reasons and suggested actions for one image pair.

Reads what earlier steps stored (matches, fits, pose) and re-estimates nothing, except the
second-motion search (``motions``: a second F on the matches off the primary model, re-assignment,
and the same fit on shuffled matches for the chance level). Each check is a small function returning
a ``Reason`` (passed, failed or skipped, with its value, threshold and one sentence); the verdict
follows: any failed "fail" check makes the result unreliable, any failed "warn" check makes it weak.
The checks, their options, defaults and sources are listed in docs/diagnosis.md.

Modules: ``metrics``, ``camera_metrics``, ``local_consistency`` and ``plane_choice`` (the numbers),
``evidence``, ``fit_quality``, ``scene``, ``calibration``, ``matching`` (the checks by family),
``motions`` (the second-motion search), ``decision`` (label, verdict, actions), ``retry`` (the option
change for ``analyze(..., retry=True)``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace

import numpy as np

from epipolar.camera import Camera
from epipolar.config import DiagnosisOptions
from epipolar.diagnose import calibration, evidence, fit_quality, matching, scene
from epipolar.diagnose.decision import ACTIONS, actions, configuration, verdict
from epipolar.diagnose.metrics import Inputs, compute_metrics
from epipolar.errors import InputError
from epipolar.results import Diagnosis, Matches, ModelFit, Pose, Reason

__all__ = ["ACTIONS", "Inputs", "compute_metrics", "diagnose", "run_deferred"]


def diagnose(
    matches: Matches,
    models: Mapping[str, ModelFit],
    pose: Pose | None,
    calibrated: bool | None = None,
    options: DiagnosisOptions | None = None,
    *,
    camera1: Camera | None = None,
    camera2: Camera | None = None,
    size1: tuple[int, int] | None = None,
    size2: tuple[int, int] | None = None,
    expected_pose: tuple[np.ndarray, np.ndarray] | None = None,
    defer_second_motion: bool = False,
) -> Diagnosis:
    """Judge one pair: verdict, configuration, metrics, reasons, actions.

    Args:
        matches: the putative matches.
        models: fits by kind; "F" always, "E" when calibrated, "H" when fitted.
        pose: the pose recovered from E (None when uncalibrated or E failed).
        calibrated: both cameras are known (default: ``camera1`` is given). Without cameras the checks
            that need K (cheirality, parallax, pose uncertainty, E vs F, focal) are skipped.
        options: check thresholds (``DiagnosisOptions``).
        camera1, camera2: the cameras, for the calibration checks and the pose uncertainty.
        size1, size2: (width, height) of the images, px, for coverage and the watermark border.
        expected_pose: prior ``cam2_from_cam1`` (R (3, 3), t (3,)) to compare with, e.g. a stereo rig's.
        defer_second_motion: leave the second-motion search (the costliest check, and one no
            escalation trigger reads) for ``run_deferred``: its metrics stay None, its reason says
            it did not run and ``Diagnosis.deferred`` names it. For an escalation's first attempt,
            which a finer one usually supersedes (``epipolar.escalation``).
    """
    opts = options or DiagnosisOptions()
    if camera1 is not None and camera2 is None:
        camera2 = camera1
    if calibrated is None:
        calibrated = camera1 is not None
    if expected_pose is not None:
        expected_pose = _check_prior(expected_pose)
    inp = Inputs(
        matches,
        models,
        pose,
        camera1 if calibrated else None,
        camera2 if calibrated else None,
        size1,
        size2,
        expected_pose,
    )
    metrics = compute_metrics(inp, opts)
    primary = inp.primary
    second = None
    deferred = opts.extra_checks and opts.second_model and defer_second_motion
    if opts.extra_checks and opts.second_model:
        # Deferred, the keys still take their place (run_deferred fills them in the same order).
        found, second = matching.second_motion_metrics(inp, inp.distinct, opts, run=not deferred)
        metrics.update(found)
    threshold = primary.threshold_px if primary is not None else None

    reasons = _reasons(metrics, primary, threshold, calibrated, expected_pose is not None, opts)
    gates = ("enough_matches", "enough_inliers", "inlier_ratio")
    if any(r.check in gates and r.passed is False and r.severity == "fail" for r in reasons):
        reasons.append(evidence.matching(metrics, opts))
    if deferred:
        reasons = [matching.NOT_RUN if r.check == "second_motion" else r for r in reasons]
    by_check = {r.check: r for r in reasons}
    return Diagnosis(
        verdict(reasons),
        configuration(by_check, metrics, calibrated),
        metrics,
        tuple(reasons),
        actions(reasons, matches.detector),
        deferred=("second_motion",) if deferred else (),
        **_second_model(second, by_check),
    )


def _second_model(second, by_check: dict[str, Reason]) -> dict:
    """``Diagnosis.second_model`` / ``second_inliers``: the second motion's, when its check failed."""
    flagged = "second_motion" in by_check and by_check["second_motion"].passed is False
    if second is None or not flagged:
        return {"second_model": None, "second_inliers": None}
    return {"second_model": second.F, "second_inliers": second.inliers}


def run_deferred(
    diagnosis: Diagnosis,
    matches: Matches,
    models: Mapping[str, ModelFit],
    options: DiagnosisOptions | None = None,
    *,
    camera1: Camera | None = None,
    camera2: Camera | None = None,
) -> Diagnosis:
    """``diagnosis`` with the checks ``diagnose(..., defer_second_motion=True)`` left out run now.

    The same ``Diagnosis`` as without deferring (metrics in the same order, the reason in its place,
    verdict, actions and second model), also after ``apply_plane_model`` added its reason: the
    search reads the matches, the primary fit and F, and the cameras, none of which that changes.
    ``matches``, ``models``, ``options`` and the cameras are those the diagnosis was made with.
    """
    if "second_motion" not in diagnosis.deferred:
        return diagnosis
    opts = options or DiagnosisOptions()
    calibrated = camera1 is not None
    camera2 = camera1 if camera2 is None else camera2
    inp = Inputs(matches, models, None, camera1, camera2 if calibrated else None)
    found, second = matching.second_motion_metrics(inp, inp.distinct, opts)
    metrics = {**diagnosis.metrics, **found}
    h = diagnosis.reason("homography")
    reason = matching.second_motion(metrics, opts, planar=h is not None and h.passed is False)
    reasons = [reason if r is matching.NOT_RUN else r for r in diagnosis.reasons]
    by_check = {r.check: r for r in reasons}
    return replace(
        diagnosis,
        verdict=verdict(reasons),
        metrics=metrics,
        reasons=tuple(reasons),
        actions=actions(reasons, matches.detector),
        deferred=(),
        **_second_model(second, by_check),
    )


def _reasons(
    metrics: dict,
    primary: ModelFit | None,
    threshold,
    calibrated: bool,
    has_prior: bool,
    opts: DiagnosisOptions,
) -> list[Reason]:
    """The checks in the order they are reported; the model checks only once matching has not failed."""
    reasons: list[Reason] = []
    if opts.extra_checks:
        reasons.append(calibration.units(metrics, threshold, opts))
        reasons.append(calibration.intrinsics(metrics, calibrated, opts))
    reasons.append(evidence.enough_matches(metrics, opts))
    if primary is not None and reasons[-1].passed:
        reasons.append(evidence.model_found(primary))
    if all(r.passed is not False for r in reasons if r.check != "intrinsics") and primary is not None:
        reasons += _model_reasons(metrics, threshold, calibrated, has_prior, opts)
    return reasons


def _model_reasons(
    metrics: dict, threshold, calibrated: bool, has_prior: bool, opts: DiagnosisOptions
) -> list[Reason]:
    """The checks of the primary model: motion, inliers, residuals, scene, calibration, second motion."""
    reasons = [evidence.motion(metrics, opts)]
    if opts.extra_checks and reasons[-1].passed:
        reasons.append(evidence.small_motion(metrics, opts))
        if reasons[-1].passed:
            reasons.append(evidence.watermark(metrics, opts))
    reasons += [
        evidence.enough_inliers(metrics, opts),
        evidence.inlier_ratio(metrics, opts),
        fit_quality.residuals(metrics, threshold, opts),
    ]
    h = scene.homography(metrics, calibrated, opts)
    reasons.append(h)
    if opts.extra_checks:
        reasons += [
            fit_quality.coverage(metrics, opts),
            scene.depth_coverage(metrics, calibrated, h.passed, opts),
            scene.rotation_only(metrics, opts),
        ]
    reasons += [scene.cheirality(metrics, calibrated, opts), scene.parallax(metrics, calibrated, opts)]
    if opts.extra_checks:
        reasons += [
            scene.viewpoint(metrics, calibrated, opts),
            scene.pose_uncertainty(metrics, calibrated, opts),
            calibration.e_vs_f(metrics, calibrated, h.passed is False, opts),
            calibration.focal(metrics, calibrated, h.passed is False, opts),
            calibration.distortion(metrics, opts),
            matching.repeated_texture(metrics, opts),
            matching.second_motion(metrics, opts, planar=h.passed is False),
            matching.prior(metrics, has_prior, opts),
        ]
    return reasons


def _check_prior(prior) -> tuple[np.ndarray, np.ndarray]:
    try:
        R, t = prior
        R = np.asarray(R, dtype=np.float64)
        t = np.asarray(t, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise InputError(
            f"expected_pose: expected a pair (R (3, 3), t (3,)), got {type(prior).__name__}"
        ) from None
    if R.shape != (3, 3) or t.shape != (3,) or not (np.isfinite(R).all() and np.isfinite(t).all()):
        raise InputError(f"expected_pose: expected finite R (3, 3) and t (3,), got {R.shape} and {t.shape}")
    if not np.allclose(R @ R.T, np.eye(3), atol=1e-3) or np.linalg.det(R) < 0:
        raise InputError("expected_pose: R is not a rotation matrix (R R^T != I or det < 0)")
    if np.linalg.norm(t) == 0:
        raise InputError("expected_pose: t has zero length; give the translation direction")
    return R, t / np.linalg.norm(t)
