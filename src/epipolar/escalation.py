"""The resolution policy of ``analyze``: start coarse, look again finer when the evidence is thin.

The first attempt detects on the working copy of ``AnalyzeOptions.max_image_side``
(``twoview.working_gray``). When a check that resolution can fix fails, or passes or fails within the
noise of its own measurement ("near its bound", see ``near_bound``), the pair is analyzed again with
twice the working side and twice the features, up to ``MAX_ESCALATIONS`` times or full resolution.
An attempt at full resolution that still has a trigger and filled its feature budget in an image
gets one more with twice the budget (``richer``): the pixels are all used, the features are not.
When matching failed at every one of them (``matching``: textured images, next to no matches),
resolution was not what the descriptor lacked: the viewpoint is (a tilt past what it survives), and
one more attempt detects on affine-simulated views (``affine``) at the first attempt's side.
When the pair escalated, every attempt is recorded in ``diagnosis.attempts`` (working side and
size, features, verdict, inliers, seconds, each stage's seconds, triggers, which one was chosen);
the result returned is the best-supported attempt (``best_supported``), not simply the last.
Everything here is deterministic: the same pair and options give the same attempts.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace
from typing import Any

from epipolar.config import AnalyzeOptions
from epipolar.diagnose.evidence import evidence_count
from epipolar.features import DETECTORS
from epipolar.results import Reason, TwoViewResult

#: At most this many finer attempts after the first (512 -> 1024 px at the defaults): each costs about
#: four times the first (SIFT works on the pixels, and doubles the image for its first octave).
MAX_ESCALATIONS = 1
#: Each finer attempt doubles the working side (4x the pixels) and the feature budget (not a learned
#: matcher's: `_more_features`).
SIDE_FACTOR = 2
#: A value is near its bound when it lies within this many standard deviations of its own
#: measurement noise (the usual 3-sigma band: a check that would flip under that noise is undecided).
SIGMAS = 3.0
#: The most features an attempt asks for.
MAX_FEATURES = 32000

#: Checks whose answer more evidence can change: counts and ratios of matches (a finer image gives
#: more and better-localized features), and angles measured in working pixels (a finer image
#: measures them with less noise). Failures of other checks (motion, watermark, viewpoint, units,
#: a prior, second motion, calibration) belong to the scene or the inputs, and do not escalate.
COUNTS = {"enough_matches", "enough_inliers"}
RATIOS = {"inlier_ratio", "homography"}
ANGLES = {"parallax", "rotation_only", "pose_uncertainty"}
#: Failed outright, these always escalate: nothing was found to judge (matching failed).
NOTHING_FOUND = {"enough_matches", "model_found", "matching"}
#: Configurations that say the evidence was missing rather than the scene wrong.
THIN_CONFIGURATIONS = {"insufficient", "no_overlap", "matching_failed"}


def triggers(result: TwoViewResult) -> list[str]:
    """Why a finer attempt could change this result: one ``"check: why"`` line per trigger.

    Unknown check names (new checks) never trigger; a check without a value or bound only triggers
    when it failed and is in ``NOTHING_FOUND``.
    """
    diagnosis = result.diagnosis
    out = []
    if diagnosis.configuration in THIN_CONFIGURATIONS:
        out.append(f"configuration: {diagnosis.configuration}")
    for reason in diagnosis.reasons:
        if reason.passed is None:
            continue
        if reason.passed is False and reason.check in NOTHING_FOUND:
            out.append(f"{reason.check}: failed")
            continue
        counted = _number(reason.value) and _number(reason.threshold)
        if reason.passed is False and reason.check in COUNTS and counted:  # near_bound: any failed count
            why = f"{reason.value:g} of {reason.threshold:g}; more features can find more"
            out.append(f"{reason.check}: failed ({why})")
            continue
        margin = near_bound(reason, result)
        if margin is not None:
            state = "failed" if reason.passed is False else "passed"
            out.append(f"{reason.check}: {state} within {margin}")
    return list(dict.fromkeys(out))


def near_bound(reason: Reason, result: TwoViewResult) -> str | None:
    """The noise band (as text) a check's value lies in around its bound, or None when clear of it.

    - counts (matches, inliers) vary like a Poisson count: sd = sqrt(bound), the inlier bound being
      at least ``weak_inliers``; a failed count always escalates (more features give more);
    - ratios (inlier ratio, H inliers / F's distinctive inliers) like a binomial share of their
      denominator n: sd = sqrt(b (1 - b) / n); H's share is moot once the off-plane inliers alone
      clear their bounds (``_depth_shown_off_plane``);
    - angles are measured from points localized to about one working pixel in each image, so their
      noise is sqrt(2) working pixels seen from the focal length: sd = sqrt(2) * threshold_px / f
      in radians (``threshold_px`` in input pixels, f the mean input focal length). The pose
      uncertainty is a standard deviation itself: near when SIGMAS times it reaches the bound.
    """
    value, bound = reason.value, reason.threshold
    if not _number(value) or not _number(bound):
        return None
    check, metrics = reason.check, result.diagnosis.metrics
    if check in COUNTS:
        if reason.passed is False:
            return "any count (failed)"
        # Fewer inliers than the diagnosis' "weak" count is thin evidence even when another check
        # (the pose uncertainty) is left to judge them.
        if check == "enough_inliers":
            bound = max(bound, result.inputs["options"]["diagnosis"]["weak_inliers"])
        sd = math.sqrt(bound)
        return f"{SIGMAS:g} sd = {SIGMAS * sd:.1f} of {bound:g}" if value - bound < SIGMAS * sd else None
    if check in RATIOS:
        n = metrics.get("num_matches") if check == "inlier_ratio" else _plane_test_inliers(metrics)
        if not _number(n) or n <= 0:
            return None
        if check == "homography" and _depth_shown_off_plane(metrics, result):
            return None
        sd = math.sqrt(max(bound * (1.0 - bound), 0.0) / n)
        return f"{SIGMAS:g} sd = {SIGMAS * sd:.3f} of {bound:g}" if abs(value - bound) < SIGMAS * sd else None
    if check in ANGLES:
        noise = _angular_noise_rad(result)
        if noise is None:
            return None
        if check == "pose_uncertainty":
            return f"{SIGMAS:g} x its sd of {bound:g} deg" if SIGMAS * value >= bound else None
        sd = noise if check == "rotation_only" else math.degrees(noise)
        return f"{SIGMAS:g} sd = {SIGMAS * sd:.3g} of {bound:g}" if abs(value - bound) < SIGMAS * sd else None
    return None


def _plane_test_inliers(metrics: dict) -> float | None:
    """The denominator of the H / F inlier share: F's distinctive inliers (``plane_metrics``)."""
    off, share = metrics.get("off_plane_inliers"), metrics.get("off_plane_share")
    if _number(off) and _number(share) and share > 0:
        return off / share
    return metrics.get("num_inliers")


def _depth_shown_off_plane(metrics: dict, result: TwoViewResult) -> bool:
    """The homography check passed on its off-plane inliers beyond their noise, whatever H's share.

    The planar label needs all three of: H's share above its bound, fewer off-plane inliers than
    ``min_inliers`` and a share of them below ``max_off_plane_share`` (``diagnose.scene.homography``).
    When the off-plane count (Poisson, sd = sqrt(bound)) or its share (binomial over the plane
    test's inliers) clears its bound by ``SIGMAS`` sd, no value of H's share within its own noise can
    make the scene planar, so H's share being near 0.8 is no reason to look again.
    """
    off, share = metrics.get("off_plane_inliers"), metrics.get("off_plane_share")
    n = _plane_test_inliers(metrics)
    if not (_number(off) and _number(share) and _number(n)) or n <= 0:
        return False
    diagnosis = result.inputs["options"]["diagnosis"]
    count_bound, share_bound = diagnosis["min_inliers"], diagnosis["max_off_plane_share"]
    count_clear = off - count_bound >= SIGMAS * math.sqrt(count_bound)
    share_clear = share - share_bound >= SIGMAS * math.sqrt(share_bound * (1.0 - share_bound) / n)
    return count_clear or share_clear


def _angular_noise_rad(result: TwoViewResult) -> float | None:
    """sqrt(2) working pixels as an angle (rad): the noise of one triangulation angle."""
    fit = result.models.get("E")
    if fit is None or result.inputs.get("camera1") is None:
        return None
    K1 = result.inputs["camera1"]["K"]
    K2 = result.inputs["camera2"]["K"]
    focal = (K1[0][0] + K1[1][1] + K2[0][0] + K2[1][1]) / 4.0
    return math.sqrt(2.0) * fit.threshold_px / focal if focal > 0 else None


def _number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def finer(opts: AnalyzeOptions, sizes: tuple[tuple[int, int], ...]) -> AnalyzeOptions | None:
    """The options of the next finer attempt, or None when the last one was at full resolution."""
    longest = max(max(size) for size in sizes)
    if opts.max_image_side is None or opts.max_image_side >= longest:
        return None
    side = opts.max_image_side * SIDE_FACTOR
    return replace(opts, max_image_side=None if side >= longest else side, max_features=_more_features(opts))


def _more_features(opts: AnalyzeOptions) -> int:
    """The budget of a finer attempt: twice as many, except for a learned matcher, which keeps the
    budget it was trained at (LightGlue: 2048 ALIKED keypoints). A cost decision: its attention grows
    with the square of the keypoints (ScanNet at 1024 px: 4096 ALIKED keypoints take 2.2x the time of
    2048 a pair), on top of the finer look's four times the pixels; whether twice the keypoints help
    is not settled (docs/benchmarks.md, "Session 8": better on ScanNet at 1024 px, not measured on the
    near sets)."""
    if DETECTORS[opts.features].learned is not None:
        return opts.max_features
    return min(opts.max_features * SIDE_FACTOR, MAX_FEATURES)


def richer(
    last: AnalyzeOptions, result: TwoViewResult, sizes: tuple[tuple[int, int], ...]
) -> AnalyzeOptions | None:
    """Twice the budget at full resolution, when ``result`` (options ``last``) ran there and an
    image filled its budget: the pixels are all used, the features are not. (The caller asks only
    when ``result`` still has a trigger.) Cheaper than a finer side: the same pixels, more kept.
    """
    more = _more_features(last)
    if finer(last, sizes) is not None or more <= last.max_features:
        return None
    counts = result.matches.counts
    capped = max(counts.get("keypoints1", 0), counts.get("keypoints2", 0)) >= last.max_features
    return replace(last, max_features=more) if capped else None


#: The affine-simulated variant of a detector (``epipolar.features``): SIFT's descriptor survives a
#: tilt of about 2 (Morel & Yu 2009), ASIFT simulates the tilts past it.
AFFINE = {"sift": "asift"}


def affine(first: AnalyzeOptions, results: list[TwoViewResult]) -> AnalyzeOptions | None:
    """The options of an affine-simulated attempt after ``results``, or None when there is none.

    Only when every attempt failed the ``matching`` check (textured images whose descriptors found
    next to no matches: not missing overlap, which does not fail it), so resolution did not help,
    and the detector has a variant in ``AFFINE``. At the first attempt's side and budget (``first``):
    every simulated view is a working copy of its own, so the first side costs the least, and the
    views bring what a finer copy could not.
    """
    simulated = AFFINE.get(first.features)
    failed = all(_failed_checks(result) >= {"matching"} for result in results)
    return replace(first, features=simulated) if failed and simulated is not None else None


def support(result: TwoViewResult) -> int:
    """How much evidence an attempt has: the inliers of its primary model (E when calibrated, else F),
    as many as the points they stand on (``diagnose.evidence.evidence_count``)."""
    metrics = result.diagnosis.metrics
    return evidence_count(metrics) if _number(metrics.get("num_inliers")) else 0


_CAUTION = {"unreliable": 0, "weak": 1, "reliable": 2}


def best_supported(results: list[TwoViewResult], reasons: list[list[str]]) -> int:
    """Index of the attempt to return.

    Support decides: the attempt with the most inliers (a tie goes to the finer one), so a finer
    attempt that finds more evidence and a problem wins over a coarse one that looked fine on less,
    and a finer attempt that found less (blur, texture only visible coarse) loses to the coarse one.
    Unless a more cautious attempt failed a check that the best-supported one still has within its
    noise band (``reasons``, its triggers): then resolution did not settle that question, and the
    most cautious such attempt is returned (on a plane at its bound, the H/F test can flip from
    "planar" to "depth" with the extra matches of a finer copy). A coarse attempt that was weak
    for a question the finer one settled (too few inliers at 512 px, 137 at 1024) does not hold
    the answer back. A thin configuration still open (``THIN_CONFIGURATIONS``) settles nothing.
    """
    chosen = _most_supported(results)
    still_open = {why.split(":", 1)[0] for why in reasons[chosen]}
    rivals = [
        i
        for i, result in enumerate(results)
        if _CAUTION[result.verdict] < _CAUTION[results[chosen].verdict]
        and ("configuration" in still_open or still_open & _failed_checks(result))
    ]
    if rivals:
        chosen = min(rivals, key=lambda i: (_CAUTION[results[i].verdict], -support(results[i])))
    return chosen


def _most_supported(results: list[TwoViewResult]) -> int:
    """Index of the attempt with the most inliers (``support``); a tie goes to the finer one."""
    return max(range(len(results)), key=lambda i: (support(results[i]), i))


def _failed_checks(result: TwoViewResult) -> set[str]:
    return {reason.check for reason in result.diagnosis.reasons if reason.passed is False}


def first_decides(results: list[TwoViewResult], reasons: list[list[str]]) -> bool:
    """Whether ``best_supported`` may return the first attempt or read its verdict: the first has
    the most support, or the best-supported attempt has a trigger (the verdicts may then decide)."""
    chosen = _most_supported(results)
    return chosen == 0 or bool(reasons[chosen])


def escalate(
    first: TwoViewResult,
    opts: AnalyzeOptions,
    sizes: tuple[tuple[int, int], ...],
    attempt: Callable[[AnalyzeOptions], TwoViewResult],
    complete: Callable[[TwoViewResult], TwoViewResult] = lambda result: result,
) -> TwoViewResult:
    """Run finer attempts while a trigger fires; return the best-supported one with every attempt.

    Args:
        first: the result of the first attempt (options ``opts``), possibly with deferred checks
            (``Diagnosis.deferred``: checks no trigger reads).
        opts: its options.
        sizes: (width, height) of the input images.
        attempt: runs one attempt with other options on the images already loaded.
        complete: runs an attempt's deferred checks. The first attempt gets them when it is
            returned or its verdict can decide (``first_decides``); otherwise a finer attempt
            supersedes it before they could change anything but its own summary, which lists them
            as ``not_run``.
    """
    results, reasons = [first], [triggers(first)]
    current = opts
    while reasons[-1] and len(results) <= MAX_ESCALATIONS:
        nxt = finer(current, sizes)
        if nxt is None:
            break
        current = nxt
        results.append(attempt(current))
        reasons.append(triggers(results[-1]))
    if reasons[-1] and (more := richer(current, results[-1], sizes)) is not None:
        results.append(attempt(more))
        reasons.append(triggers(results[-1]))
    simulated = affine(opts, results)
    if simulated is not None:
        results.append(attempt(simulated))
        reasons.append(triggers(results[-1]))
    if len(results) == 1:
        return complete(first)
    if first_decides(results, reasons):
        results[0] = complete(first)
    chosen = best_supported(results, reasons)
    attempts = tuple(
        _summary(result, why, i == chosen, opts.features)
        for i, (result, why) in enumerate(zip(results, reasons, strict=True))
    )
    picked = results[chosen]
    timings = dict(picked.timings)
    if "load" in first.timings:  # the images were loaded once, before the first attempt
        timings.setdefault("load", first.timings["load"])
    timings["total"] = sum(r.timings.get("total", 0.0) for r in results)
    return replace(picked, diagnosis=replace(picked.diagnosis, attempts=attempts), timings=timings)


def _summary(result: TwoViewResult, why: list[str], chosen: bool, features: str) -> dict[str, Any]:
    """One attempt's record; ``features``: the first attempt's detector (named when this one differs)."""
    opts = result.inputs["options"]
    changes = {"max_image_side": opts["max_image_side"], "max_features": opts["max_features"]}
    if opts["features"] != features:
        changes["features"] = opts["features"]
    out = result.diagnosis.summary(changes=changes)
    out.update(
        {
            "working_size": result.inputs.get("working_size"),
            "num_matches": len(result.matches),
            "num_inliers": result.diagnosis.metrics.get("num_inliers") or 0,
            "support": support(result),
            "seconds": result.timings.get("total"),
            "timings": dict(result.timings),
            "escalate_because": why,
            "chosen": chosen,
        }
    )
    return out
