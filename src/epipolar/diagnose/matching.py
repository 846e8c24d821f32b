"""Matching pathologies (repeated texture, a second motion) and agreement with an expected pose."""

from __future__ import annotations

import numpy as np

from epipolar.config import DiagnosisOptions
from epipolar.diagnose.metrics import Inputs
from epipolar.estimation.backends import BACKENDS, RansacSettings
from epipolar.estimation.fits import fit_fundamental
from epipolar.results import Reason

SECOND_MODEL_ITERATIONS = 600


def second_motion_metrics(inp: Inputs, distinct: np.ndarray, opts: DiagnosisOptions) -> dict:
    """Fit F again on the outliers; strong support means a second rigid motion (a moving object)."""
    out = {"second_model_inliers": None}
    primary = inp.primary
    if primary is None or not primary.ok:
        return out
    # Clear outliers only: matches just over the threshold belong to the first motion (same geometry,
    # larger noise) and would hand a refit the first model again.
    rest = np.flatnonzero(distinct & (primary.residuals > opts.second_model_factor * primary.threshold_px))
    if rest.size < max(opts.min_inliers, 8):
        out["second_model_inliers"] = 0
        return out
    backend = primary.backend if primary.backend in BACKENDS else None
    # A motion worth reporting holds at least half of these matches; 7-point samples then find it with
    # 99 % confidence in log(0.01) / log(1 - 0.5^7) = 588 iterations, so 600 are enough (and cheap).
    settings = RansacSettings(seed=0, confidence=0.99, max_iterations=SECOND_MODEL_ITERATIONS)
    fit = fit_fundamental(
        inp.matches.pts1[rest], inp.matches.pts2[rest], primary.threshold_px, backend, settings
    )
    out["second_model_inliers"] = fit.num_inliers if fit.ok else 0
    return out


def repeated_texture(m: dict, opts: DiagnosisOptions) -> Reason:
    share = m.get("many_to_one_share")
    if share is None:
        return Reason(
            "repeated_texture",
            None,
            opts.max_many_to_one_share,
            None,
            "Skipped: keypoint indices unknown (matches given by the caller).",
            "warn",
        )
    ok = share <= opts.max_many_to_one_share
    text = f"{share:.0%} of the matches share their image-2 keypoint with another match" + (
        "." if ok else ": repeated texture; the ratio test cannot tell the copies apart."
    )
    return Reason("repeated_texture", share, opts.max_many_to_one_share, ok, text, severity="warn")


def second_motion(m: dict, opts: DiagnosisOptions) -> Reason:
    n2 = m.get("second_model_inliers")
    if n2 is None:
        return Reason(
            "second_motion", None, None, None, "Skipped: no primary model or check disabled.", "warn"
        )
    need = max(opts.weak_inliers, int(np.ceil(opts.min_second_model_share * m["num_inliers"])))
    ok = n2 < need
    text = f"A second F on the outliers keeps {n2} matches (a second motion needs {need})" + (
        "." if ok else ": part of the scene moves differently (moving objects) or two surfaces compete."
    )
    return Reason("second_motion", n2, need, ok, text, severity="warn")


def prior(m: dict, given: bool, opts: DiagnosisOptions) -> Reason:
    """Against an expected pose (e.g. a calibrated rig): swapped images, or calibration / pairing wrong."""
    rot, trans, swapped = (
        m.get("prior_rotation_error_deg"),
        m.get("prior_translation_error_deg"),
        m.get("prior_swapped_error_deg"),
    )
    if not given or rot is None:
        why = "no expected pose given" if not given else "no pose was recovered"
        return Reason("prior", None, opts.max_prior_error_deg, None, f"Skipped: {why}.")
    error = max(rot, trans)
    if error <= opts.max_prior_error_deg:
        return Reason(
            "prior",
            error,
            opts.max_prior_error_deg,
            True,
            f"The pose agrees with the expected one (rotation {rot:.1f} deg, translation {trans:.1f} deg).",
        )
    if swapped <= opts.max_prior_error_deg:
        text = (
            f"The pose is the inverse of the expected one (off by {swapped:.1f} deg as swapped, "
            f"translation flipped by {trans:.0f} deg): image 1 and image 2 look swapped."
        )
        return Reason("prior", error, opts.max_prior_error_deg, False, text)
    return Reason(
        "prior",
        error,
        opts.max_prior_error_deg,
        False,
        f"The pose is {rot:.1f} deg (rotation) / {trans:.1f} deg (translation) off the expected one: the "
        "calibration or the pairing is wrong.",
    )
