"""``analyze``: the whole two-view pipeline for one image pair.

images -> grayscale -> features -> matches -> F (+ E with cameras, + H) -> pose and points ->
diagnosis. Each stage is timed; nothing is computed twice.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from epipolar.camera import Camera, as_camera
from epipolar.config import AnalyzeOptions, make_options
from epipolar.diagnose import diagnose
from epipolar.errors import CalibrationError, InputError
from epipolar.estimation.backends import RansacSettings
from epipolar.estimation.fits import (
    H_THRESHOLD_FACTOR,
    MIN_POINTS,
    failed_fit,
    fit_essential,
    fit_fundamental,
    fit_homography,
)
from epipolar.estimation.homography_pose import apply_plane_model
from epipolar.estimation.pose_recovery import recover_pose
from epipolar.features import detect, match
from epipolar.io.images import image_size, load_image, to_gray
from epipolar.io.masks import load_mask, working_mask
from epipolar.results import Matches, ModelFit, TwoViewResult


def analyze(
    image1: Any,
    image2: Any,
    camera1: Camera | np.ndarray | None = None,
    camera2: Camera | np.ndarray | None = None,
    *,
    matches: Matches | tuple[np.ndarray, np.ndarray] | None = None,
    expected_pose: tuple[np.ndarray, np.ndarray] | None = None,
    retry: bool = False,
    mask1: Any = None,
    mask2: Any = None,
    options: AnalyzeOptions | None = None,
    preset: str | None = None,
    **overrides: Any,
) -> TwoViewResult:
    """Analyze one image pair: matches, F / E / H, pose, points and a verdict.

    Args:
        image1, image2: paths or arrays ((H, W) gray or (H, W, 3) BGR, uint8).
        camera1: intrinsics of image 1, a ``Camera`` or a (3, 3) K; None for the uncalibrated case.
        camera2: intrinsics of image 2; defaults to ``camera1`` (one camera moved).
        matches: skip detection and use these correspondences (a ``Matches`` or ``(pts1, pts2)``,
            (N, 2) pixels of the input images).
        expected_pose: prior ``cam2_from_cam1`` ``(R (3, 3), t (3,))``, e.g. a calibrated rig's; the
            diagnosis then checks the estimate against it (swapped images, wrong calibration or pairing).
        retry: when the verdict is not reliable and a failed check names an option change that may help
            (SIFT or more features, a looser threshold, cross-check), run once more with it; the better
            result is returned and ``diagnosis.attempts`` records both.
        mask1, mask2: optional feature masks of image 1 / 2 (arrays or image files of the image's size,
            non-zero = detect here), e.g. to leave out moving objects or a static overlay.
        options, preset: base options (an ``AnalyzeOptions`` or a preset name from ``config.PRESETS``).
        **overrides: any field of ``AnalyzeOptions`` or ``DiagnosisOptions`` (e.g. ``features="sift"``,
            ``threshold_px=2.0``, ``min_inlier_ratio=0.2``); unknown names raise ``OptionError``.

    Returns:
        TwoViewResult. ``result.pose.R``, ``result.pose.t`` are ``cam2_from_cam1`` with ``|t| = 1``;
        degenerate input (too few matches, identical images, a plane) is not an exception but a
        result whose ``diagnosis.verdict`` is "unreliable" or "weak" with the reasons.
    """
    start = time.perf_counter()
    opts = make_options(options, preset, **overrides)
    timings: dict[str, float] = {}

    tic = time.perf_counter()
    pair = _load(image1, image2, camera1, camera2, mask1, mask2, matches)
    timings["load"] = time.perf_counter() - tic

    def attempt(attempt_opts: AnalyzeOptions, spent: dict[str, float]) -> TwoViewResult:
        return _analyze_loaded(pair, matches, expected_pose, attempt_opts, spent, time.perf_counter())

    result = attempt(opts, timings)
    result.timings["total"] = time.perf_counter() - start
    if opts.escalate and matches is None:
        from epipolar.escalation import escalate

        sizes = (image_size(pair.img1), image_size(pair.img2))
        result = escalate(result, opts, sizes, lambda finer: attempt(finer, {}))
    if retry:
        result = _retry(
            result, image1, image2, camera1, camera2, matches, expected_pose, opts, (mask1, mask2)
        )
    return result


@dataclass(frozen=True, eq=False)
class _LoadedPair:
    """The decoded images, their cameras and feature masks (None: none), and how to name the inputs."""

    img1: np.ndarray
    img2: np.ndarray
    cam1: Camera | None
    cam2: Camera | None
    masks: tuple[np.ndarray | None, np.ndarray | None]
    described: tuple[str, str]


def _load(image1, image2, camera1, camera2, mask1, mask2, matches) -> _LoadedPair:
    img1, img2 = load_image(image1, "image1"), load_image(image2, "image2")
    cam1, cam2 = _cameras(camera1, camera2, image_size(img1), image_size(img2))
    if matches is not None and (mask1 is not None or mask2 is not None):
        raise InputError("mask1, mask2: masks restrict detection; expected no masks with given matches")
    masks = (load_mask(mask1, "mask1", image_size(img1)), load_mask(mask2, "mask2", image_size(img2)))
    return _LoadedPair(img1, img2, cam1, cam2, masks, (_describe(image1), _describe(image2)))


def _analyze_loaded(
    pair: _LoadedPair, matches, expected_pose, opts: AnalyzeOptions, timings, start
) -> TwoViewResult:
    """One attempt on images already loaded: features (or the given matches), fits, pose, diagnosis."""
    working_size = None
    if matches is None:
        found, working_size = _detect_and_match(pair.img1, pair.img2, opts, timings, pair.masks)
    else:
        found = matches if isinstance(matches, Matches) else Matches.from_points(*matches)
    cam1, cam2 = pair.cam1, pair.cam2

    tic = time.perf_counter()
    models = _fit_models(found, cam1, cam2, opts)
    timings["estimation"] = time.perf_counter() - tic

    tic = time.perf_counter()
    pose = None
    if "E" in models:
        pose = recover_pose(
            models["E"],
            found.pts1,
            found.pts2,
            cam1,
            cam2,
            opts.min_triangulation_angle_deg,
            correct=opts.correct_matches,
        )
    timings["pose"] = time.perf_counter() - tic

    tic = time.perf_counter()
    size1, size2 = image_size(pair.img1), image_size(pair.img2)
    diagnosis = diagnose(
        found,
        models,
        pose,
        calibrated=cam1 is not None,
        options=opts.diagnosis,
        camera1=cam1,
        camera2=cam2,
        size1=size1,
        size2=size2,
        expected_pose=expected_pose,
    )
    pose, diagnosis = apply_plane_model(
        found, models, pose, diagnosis, cam1, cam2, opts.min_triangulation_angle_deg, opts.diagnosis
    )
    timings["diagnosis"] = time.perf_counter() - tic
    timings["total"] = time.perf_counter() - start

    inputs = {
        "image1": pair.described[0],
        "image2": pair.described[1],
        "size1": list(size1),
        "size2": list(size2),
        "working_size": working_size,
        "calibrated": cam1 is not None,
        "masks": [m is not None for m in pair.masks],
        "camera1": None if cam1 is None else cam1.to_dict(),
        "camera2": None if cam2 is None else cam2.to_dict(),
        "options": opts.to_dict(),
    }
    return TwoViewResult(
        inputs=inputs, matches=found, models=models, pose=pose, diagnosis=diagnosis, timings=timings
    )


def _retry(
    result, image1, image2, camera1, camera2, matches, expected_pose, opts, masks=(None, None)
) -> TwoViewResult:
    from dataclasses import replace

    from epipolar.diagnose.retry import better, retry_overrides

    change = retry_overrides(result.diagnosis, opts, matches_given=matches is not None)
    if result.verdict == "reliable" or change is None:
        return result
    second = analyze(
        image1,
        image2,
        camera1,
        camera2,
        matches=matches,
        expected_pose=expected_pose,
        mask1=masks[0],
        mask2=masks[1],
        options=opts,
        **change,
    )
    # Each side keeps the attempts of its own escalation, if it escalated.
    # An escalated second attempt records its working sides: keep the retry's change in each.
    retried = tuple({**a, "changes": {**change, **a["changes"]}} for a in second.diagnosis.attempts)
    attempts = (result.diagnosis.attempts or (result.diagnosis.summary(changes={}),)) + (
        retried or (second.diagnosis.summary(changes=change),)
    )
    chosen = second if better(result.diagnosis, second.diagnosis) else result
    return replace(chosen, diagnosis=replace(chosen.diagnosis, attempts=attempts))


def _cameras(camera1, camera2, size1, size2) -> tuple[Camera | None, Camera | None]:
    cam1 = as_camera(camera1, "camera1")
    cam2 = as_camera(camera2, "camera2")
    if cam1 is None and cam2 is not None:
        raise InputError("camera1: expected a camera when camera2 is given, got None")
    if cam1 is None:
        return None, None
    if cam2 is None:
        if size1 != size2:
            raise CalibrationError(
                f"camera2: image1 is {size1[0]}x{size1[1]} and image2 is {size2[0]}x{size2[1]}, "
                "but only one camera was given; pass camera2 for the second image"
            )
        cam2 = cam1
    cam1.check_image_size(*size1, name="camera1")
    cam2.check_image_size(*size2, name="camera2")
    return cam1, cam2


def _detect_and_match(img1, img2, opts: AnalyzeOptions, timings: dict[str, float], masks=(None, None)):
    """Matches of the two images and the (width, height) of image 1's working copy."""
    tic = time.perf_counter()
    features, sizes = [], []
    for image, mask in zip((img1, img2), masks, strict=True):
        gray, scale = working_gray(image, opts.max_image_side)
        sizes.append([int(gray.shape[1]), int(gray.shape[0])])
        mask = working_mask(mask, gray.shape)
        features.append(detect(gray, opts.features, opts.max_features, scale=scale, mask=mask))
    timings["detection"] = time.perf_counter() - tic
    tic = time.perf_counter()
    found = match(features[0], features[1], ratio=opts.ratio, cross_check=opts.cross_check, top_k=opts.top_k)
    timings["matching"] = time.perf_counter() - tic
    return found, sizes[0]


#: Frames wider than this (long / short side) keep the pixels of a frame of this aspect ratio: an
#: image's area, not its longer side, sets how much evidence it can give (3:2, the common photo).
WIDEST_ASPECT = 1.5


def working_gray(image: np.ndarray, max_side: int | None) -> tuple[np.ndarray, tuple[float, float]]:
    """Grayscale once, downscaled (INTER_AREA) so the longer side is at most ``max_side``, or, for a
    frame wider than ``WIDEST_ASPECT``, so that it keeps the pixels of a ``WIDEST_ASPECT`` frame of
    that side (KITTI's 1241x376 becomes 761x230 at 512, not 512x155).

    Returns the image and its per-axis scale ``(sx, sy)``: rounding each side on its own makes them
    differ (3072x2048 at 1024 px is 1024x683, sy = 683/2048, not 1/3), and one shared factor would
    stretch the points by up to a pixel.
    """
    gray = to_gray(image)
    longer = max(gray.shape)
    if max_side is None or longer <= max_side:
        return gray, (1.0, 1.0)
    pixels = max_side * max_side / WIDEST_ASPECT
    scale = max(max_side / longer, float(np.sqrt(pixels / (gray.shape[0] * gray.shape[1]))))
    if scale >= 1.0:
        return gray, (1.0, 1.0)
    size = (max(1, round(gray.shape[1] * scale)), max(1, round(gray.shape[0] * scale)))
    resized = cv2.resize(gray, size, interpolation=cv2.INTER_AREA)
    return resized, (size[0] / gray.shape[1], size[1] / gray.shape[0])


def _fit_models(
    found: Matches, cam1: Camera | None, cam2: Camera | None, opts: AnalyzeOptions
) -> dict[str, ModelFit]:
    settings = RansacSettings(seed=opts.seed, confidence=opts.confidence, max_iterations=opts.max_iterations)
    # threshold_px is in pixels of the images the features were found in (the working copies):
    # a keypoint's noise is about a pixel there, whatever the input resolution.
    threshold = opts.threshold_px / found.working_scale
    n = len(found)
    # Our own matches carry their descriptor distance: sample the closest first (PROSAC). The
    # caller's matches have none (NaN) and are sampled uniformly, whatever their order.
    scores = -found.distances if n and np.all(np.isfinite(found.distances)) else None
    kinds = ["F"] + (["E"] if cam1 is not None else []) + (["H"] if opts.fit_homography else [])
    models: dict[str, ModelFit] = {}
    for kind in kinds:
        # Below the diagnosis' minimum (8) F is not even attempted: too few matches is "insufficient".
        needed = max(MIN_POINTS[kind], opts.diagnosis.min_matches) if kind == "F" else MIN_POINTS[kind]
        if n < needed:
            message = f"{n} matches, at least {needed} needed"
            models[kind] = failed_fit(kind, n, threshold, opts.backend, message)
        elif kind == "F":
            models[kind] = fit_fundamental(found.pts1, found.pts2, threshold, opts.backend, settings, scores)
        elif kind == "E":
            models[kind] = fit_essential(
                found.pts1, found.pts2, cam1, cam2, threshold, opts.backend, settings, scores
            )
        else:
            models[kind] = fit_homography(
                found.pts1, found.pts2, threshold * H_THRESHOLD_FACTOR, opts.backend, settings, scores
            )
    return models


def _describe(source: Any) -> str:
    if isinstance(source, (str, Path)):
        return str(source)
    shape = getattr(source, "shape", None)
    return f"<array {tuple(shape)}>" if shape is not None else f"<{type(source).__name__}>"
