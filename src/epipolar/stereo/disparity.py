"""Dense disparity on a rectified pair: SGBM (default) or BM, range from sparse matches, holes filled.

Conventions (docs/conventions.md): the disparity map is of the **left** image, float32 pixels,
``x_right = x_left - d``; NaN marks pixels without a value.

What this adds to the usual ``StereoSGBM`` recipe, and why (numbers on the Middlebury pairs of
docs/benchmarks.md):

- The disparity search range comes from sparse matches (robust min / max with a margin) unless given.
  A fixed ``numDisparities=128`` misses every disparity beyond it (Aloe reaches 211) and wastes time
  below the scene's minimum.
- The images are padded on the left by the largest disparity searched. OpenCV's matchers leave the
  leftmost ``minDisparity + numDisparities`` columns without a value (their search would leave the right
  image); with the padding those columns get a value wherever the scene is close enough to be seen.
- Left-right consistency is the matcher's own check (``disp12MaxDiff``, 1 px), then OpenCV's speckle
  filter removes small islands.
- Holes (occlusions, rejected pixels) are filled along the row with the *smaller* of the nearest valid
  disparities to the left and right: a hole next to a depth edge is almost always occluded background
  (the usual occlusion filling, e.g. Hirschmueller 2008, section 3.6).
- Optional WLS (``cv2.ximgproc`` disparity filter, needs the right-view disparity: twice the matching).
- SGBM runs on grey images by default: on both pairs it is ~25 % faster than BGR at equal bad-2.0.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Literal

import cv2
import numpy as np

from epipolar.errors import InputError, OptionError
from epipolar.io.images import to_gray
from epipolar.stereo.sparse import RectifiedMatches, match_pair
from epipolar.validation import ranged, replace_options, validate

#: Range used when sparse matching gives too little to go on: 0-128 px, the default of OpenCV's
#: stereo_match sample for a 1024 px wide image (width / 8, rounded up to a multiple of 16).
DEFAULT_RANGE = (0, 128)
#: Matches on a rectified pair are kept for the range when |dy| is at most this (px).
RANGE_MAX_DY_PX = 2.0
#: Fewest usable matches to trust a range estimate.
RANGE_MIN_MATCHES = 20


@dataclass(frozen=True)
class DisparityOptions:
    """Options of :func:`compute_disparity`; unknown names raise (``DisparityOptions(**kw)``).

    Attributes:
        method: ``"sgbm"`` (semi-global, 3-way) or ``"bm"`` (block matching).
        min_disparity, num_disparities: search range in px (``num`` a multiple of 16); None = from
            sparse matches. Giving one fixes only that one.
        block_size: matching window side in px (odd).
        color: match the BGR images (SGBM only; P1, P2 scale with the channels) instead of grey.
        uniqueness: percent margin of the best cost over the second best.
        lr_max_diff: largest left-right disparity disagreement in px (negative disables the check).
        speckle_window, speckle_range: OpenCV speckle filter (pixels, px), window 0 disables.
        pad: pad on the left so the leftmost columns get values.
        fill_holes: fill invalid pixels from their row neighbours (background wins).
        wls: edge-aware WLS filtering with left-right confidence (cv2.ximgproc); twice the matching.
        wls_lambda, wls_sigma: WLS smoothness and colour sensitivity.
        range_margin: extra px on each side of the sparse range, also at least 15 % of its span.
    """

    method: Literal["sgbm", "bm"] = "sgbm"
    min_disparity: int | None = None
    num_disparities: int | None = None
    block_size: int = ranged(5, 1)
    color: bool = False
    uniqueness: int = ranged(10, 0, 100)
    lr_max_diff: int = 1
    speckle_window: int = ranged(100, 0)
    speckle_range: int = ranged(2, 0)
    pad: bool = True
    fill_holes: bool = True
    wls: bool = False
    wls_lambda: float = ranged(8000.0, 0.0, None, closed="()")
    wls_sigma: float = ranged(1.5, 0.0, None, closed="()")
    range_margin: float = ranged(8.0, 0.0)

    def __post_init__(self) -> None:
        validate(self)
        if self.block_size < 1 or self.block_size % 2 == 0 or (self.method == "bm" and self.block_size < 5):
            raise OptionError(f"block_size: expected an odd size (>= 5 for bm), got {self.block_size}")
        if self.num_disparities is not None and (self.num_disparities <= 0 or self.num_disparities % 16):
            message = f"num_disparities: expected a positive multiple of 16, got {self.num_disparities}"
            raise OptionError(message)


@dataclass(frozen=True)
class DisparityResult:
    """A disparity map of the left image and how it was obtained.

    Attributes:
        disparity: (H, W) float32 px, NaN where invalid.
        confidence: (H, W) float32 in [0, 1]: ``1 / (1 + local disparity std px)`` on measured pixels, 0
            where filled or invalid (with WLS: its left-right confidence).
        measured: (H, W) bool, True where the matcher gave a value (before hole filling).
        min_disparity, num_disparities: search range used (px).
        range_source: ``"sparse"``, ``"given"`` or ``"default"`` (too few sparse matches).
        sparse: statistics of the sparse matches (count, |dy|, disparity percentiles), empty if unused.
        timings: seconds per stage.
    """

    disparity: np.ndarray
    confidence: np.ndarray
    measured: np.ndarray
    min_disparity: int
    num_disparities: int
    range_source: str
    sparse: dict = field(default_factory=dict)
    timings: dict = field(default_factory=dict)

    @property
    def density(self) -> float:
        """Share of pixels with a value."""
        return float(np.isfinite(self.disparity).mean())


def range_from_matches(matches: RectifiedMatches, margin: float = 8.0) -> tuple[tuple[int, int] | None, dict]:
    """Disparity search range ``(min_disparity, num_disparities)`` from sparse matches, or None.

    Uses the matches with |dy| <= RANGE_MAX_DY_PX; the 1st and 99th percentiles of their disparities
    (robust to the odd wrong match), lowered by ``max(margin, 10 % of the span)`` and raised by
    ``max(margin, 40 % of the span)``: features under-sample near, thin structures (Aloe's leaves reach
    211 px where its sparse matches stop near 120), and a disparity above the range is lost for good.
    ``num`` is rounded up to a multiple of 16 as OpenCV requires. None when fewer than
    RANGE_MIN_MATCHES remain.
    """
    info = matches.dy_stats()
    keep = np.abs(matches.dy) <= RANGE_MAX_DY_PX
    info["range_matches"] = int(np.count_nonzero(keep))
    if info["range_matches"] < RANGE_MIN_MATCHES:
        return None, info
    lo, hi = np.percentile(matches.disparity[keep], [1, 99])
    info["disparity_p1_px"], info["disparity_p99_px"] = float(lo), float(hi)
    low = int(np.floor(lo - max(margin, 0.1 * (hi - lo))))
    high = int(np.ceil(hi + max(margin, 0.4 * (hi - lo))))
    num = max(16, 16 * int(np.ceil((high - low) / 16)))
    return (low, num), info


def compute_disparity(
    left: np.ndarray,
    right: np.ndarray,
    options: DisparityOptions | None = None,
    matches: RectifiedMatches | None = None,
    **overrides,
) -> DisparityResult:
    """Disparity map of the left image of a rectified pair.

    Args:
        left, right: (H, W) or (H, W, 3) uint8 (BGR), same size, rectified (epipolar lines are rows).
        options: DisparityOptions; keyword ``overrides`` replace single fields.
        matches: sparse matches already computed on this pair (the range then costs nothing).

    Returns:
        DisparityResult with float32 px disparity (NaN invalid), a confidence map and timings.
    """
    opts = replace_options(options or DisparityOptions(), **overrides)
    if left.shape[:2] != right.shape[:2]:
        raise InputError(f"right: expected the left image's size {left.shape[:2]}, got {right.shape[:2]}")
    timings: dict[str, float] = {}
    start = time.perf_counter()
    gray_left, gray_right = to_gray(left), to_gray(right)
    sparse: dict = {}
    if opts.min_disparity is not None and opts.num_disparities is not None:
        low, num, source = opts.min_disparity, opts.num_disparities, "given"
    else:
        if matches is None:
            matches = match_pair(gray_left, gray_right)
        estimate, sparse = range_from_matches(matches, opts.range_margin)
        low, num, source = (*estimate, "sparse") if estimate else (*DEFAULT_RANGE, "default")
        if opts.min_disparity is not None:
            low, source = opts.min_disparity, "given"
        if opts.num_disparities is not None:
            num, source = opts.num_disparities, "given"
    timings["range_s"] = time.perf_counter() - start

    start = time.perf_counter()
    use_color = opts.color and opts.method == "sgbm" and left.ndim == 3 and right.ndim == 3
    img_left, img_right = (left, right) if use_color else (gray_left, gray_right)
    pad = max(0, low + num) if opts.pad else 0
    if pad:
        img_left = cv2.copyMakeBorder(img_left, 0, 0, pad, 0, cv2.BORDER_REPLICATE)
        img_right = cv2.copyMakeBorder(img_right, 0, 0, pad, 0, cv2.BORDER_REPLICATE)
    matcher = _matcher(opts, low, num, 3 if use_color else 1)
    raw = matcher.compute(img_left, img_right)
    timings["match_s"] = time.perf_counter() - start

    # OpenCV writes (minDisparity - 1) * 16 where it has no value.
    measured = np.ascontiguousarray(raw[:, pad:] >= low * 16)
    confidence = None
    if opts.wls:
        start = time.perf_counter()
        raw, wls_confidence = _wls(opts, matcher, raw, img_left, img_right)
        confidence = (wls_confidence[:, pad:] / 255.0).astype(np.float32)
        timings["wls_s"] = time.perf_counter() - start
    disparity = raw[:, pad:].astype(np.float32) / 16.0
    disparity[raw[:, pad:] < low * 16] = np.nan
    start = time.perf_counter()
    if opts.fill_holes:
        disparity = fill_holes(disparity)
    timings["fill_s"] = time.perf_counter() - start
    if confidence is None:
        confidence = _confidence(disparity, measured)
    else:
        confidence[~np.isfinite(disparity)] = 0.0
    timings["total_s"] = sum(timings.values())
    return DisparityResult(disparity, confidence, measured, int(low), int(num), source, sparse, timings)


def _matcher(opts: DisparityOptions, low: int, num: int, channels: int):
    bs = opts.block_size
    try:
        if opts.method == "bm":
            matcher = cv2.StereoBM_create(num, bs)
            matcher.setMinDisparity(low)
        else:
            # P1, P2 as OpenCV's stereo_match sample: 8 and 32 x channels x block area.
            matcher = cv2.StereoSGBM_create(
                minDisparity=low,
                numDisparities=num,
                blockSize=bs,
                P1=8 * channels * bs * bs,
                P2=32 * channels * bs * bs,
                mode=cv2.STEREO_SGBM_MODE_SGBM_3WAY,
            )
        matcher.setUniquenessRatio(opts.uniqueness)
        matcher.setDisp12MaxDiff(opts.lr_max_diff)
        matcher.setSpeckleWindowSize(opts.speckle_window)
        matcher.setSpeckleRange(opts.speckle_range)
    except cv2.error as exc:
        raise OptionError(f"disparity options rejected by OpenCV: {exc.err}") from None
    return matcher


def _wls(opts, matcher, raw_left, img_left, img_right):
    right_matcher = cv2.ximgproc.createRightMatcher(matcher)
    raw_right = right_matcher.compute(img_right, img_left)
    wls = cv2.ximgproc.createDisparityWLSFilter(matcher)
    wls.setLambda(opts.wls_lambda)
    wls.setSigmaColor(opts.wls_sigma)
    filtered = wls.filter(raw_left, img_left, disparity_map_right=raw_right)
    return filtered, wls.getConfidenceMap()


def fill_holes(disparity: np.ndarray) -> np.ndarray:
    """Fill NaN pixels of a (H, W) float32 disparity map along their row, background first.

    Each hole pixel takes the smaller of the nearest valid disparities to its left and right in the
    same row (the one valid side when the hole touches the border). Rows without any value stay NaN.
    """
    d = np.asarray(disparity, dtype=np.float32)
    valid = np.isfinite(d)
    if valid.all():
        return d.copy()
    height, width = d.shape
    columns = np.arange(width, dtype=np.int32)
    # Column of the nearest valid pixel at or before / at or after each pixel (-1 / width: none).
    before = np.maximum.accumulate(np.where(valid, columns, np.int32(-1)), axis=1)
    after = np.minimum.accumulate(np.where(valid, columns, np.int32(width))[:, ::-1], axis=1)[:, ::-1]
    holes = np.flatnonzero(~valid)  # gather only where needed: holes are a minority
    row_start = (holes // width) * width
    b, a = before.ravel()[holes], after.ravel()[holes]
    flat = d.ravel()
    from_left = np.where(b >= 0, flat[row_start + np.maximum(b, 0)], np.inf)
    from_right = np.where(a < width, flat[row_start + np.minimum(a, width - 1)], np.inf)
    filled = np.minimum(from_left, from_right)
    filled[np.isinf(filled)] = np.nan
    out = d.copy()
    out.ravel()[holes] = filled
    return out


def _confidence(disparity: np.ndarray, measured: np.ndarray) -> np.ndarray:
    """1 / (1 + local std of the disparity in px over 5x5) on measured pixels, 0 elsewhere."""
    d = np.nan_to_num(disparity, nan=0.0).astype(np.float32)
    mean = cv2.blur(d, (5, 5))
    var = np.maximum(cv2.blur(d * d, (5, 5)) - mean * mean, 0.0)
    confidence = 1.0 / (1.0 + np.sqrt(var))
    confidence[~measured] = 0.0
    return confidence.astype(np.float32)
