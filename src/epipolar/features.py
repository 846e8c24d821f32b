"""Feature detection and matching.

Registries, not flags: ``DETECTORS`` maps a name to a factory, and every user-facing list of choices
(CLI, options validation) is read from it. Images are converted to grayscale once, by the caller.
``"xfeat"`` and ``"aliked"`` are learned (XFeat keypoints matched by LighterGlue, ALIKED keypoints
by LightGlue: the optional ``learned`` extra): their code lives in ``epipolar.learned`` and is
imported only when it is used, so torch is never loaded for the OpenCV detectors.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np

from epipolar.errors import BackendError, InputError
from epipolar.results import Matches


@dataclass(frozen=True)
class DetectorSpec:
    """How to build one OpenCV detector and compare its descriptors.

    ``learned`` names a matcher of ``epipolar.learned`` (``create`` is then None): detection and
    matching go through the model instead of OpenCV and brute force.
    """

    create: Callable[[int], cv2.Feature2D] | None
    norm: int  # cv2.NORM_HAMMING for binary descriptors, cv2.NORM_L2 for float ones
    learned: str | None = None
    descriptor_size: int | None = None  # learned descriptors' length (OpenCV's come from the detector)
    #: Keypoints come from several simulated views of each image (ASIFT): one scene point found in
    #: two views lands a fraction of a pixel apart, and its matches repeat one correspondence.
    simulated_views: bool = False


def _create_orb(max_features: int) -> cv2.Feature2D:
    # FAST threshold 20 and 8 levels at 1.2 are OpenCV's (and ORB-SLAM's) defaults.
    return cv2.ORB_create(nfeatures=max_features)


def _create_sift(max_features: int) -> cv2.Feature2D:
    return cv2.SIFT_create(nfeatures=max_features)


def _create_asift(max_features: int) -> cv2.Feature2D:
    # Affine-SIFT (Morel & Yu 2009): SIFT on views of each image tilted by sqrt(2)^k, k < 5, at
    # in-plane rotations 72 / t deg apart: for tilts far past SIFT's own tolerance (about 2), some
    # pair of views is within it of each other. OpenCV's defaults are the paper's. Each view gets
    # the whole budget; ``detect`` keeps the strongest overall.
    return cv2.AffineFeature.create(cv2.SIFT_create(nfeatures=max_features))


def _create_akaze(max_features: int) -> cv2.Feature2D:
    # AKAZE has no feature budget; the strongest responses are kept after detection instead.
    # In OpenCV 5 contrib wheels AKAZE lives in xfeatures2d.
    factory = getattr(cv2, "AKAZE_create", None) or cv2.xfeatures2d.AKAZE_create
    return factory()


DETECTORS: dict[str, DetectorSpec] = {
    "orb": DetectorSpec(_create_orb, cv2.NORM_HAMMING),
    "sift": DetectorSpec(_create_sift, cv2.NORM_L2),
    "akaze": DetectorSpec(_create_akaze, cv2.NORM_HAMMING),
    "asift": DetectorSpec(_create_asift, cv2.NORM_L2, simulated_views=True),
    "xfeat": DetectorSpec(None, cv2.NORM_L2, learned="lighterglue", descriptor_size=64),
    "aliked": DetectorSpec(None, cv2.NORM_L2, learned="lightglue", descriptor_size=128),
}


@dataclass(frozen=True, eq=False)
class Features:
    """Keypoints of one image.

    Attributes:
        pts: (K, 2) float64 pixel (x, y) at the input image's resolution.
        descriptors: (K, D) uint8 (binary) or float32 descriptors.
        responses: (K,) detector response, larger is stronger.
        sizes: (K,) keypoint diameter in px (input resolution); NaN for the learned detectors (no scale).
        detector: registry name.
        scale: ``(sx, sy)``, pixels of the image the features were found in per input pixel
            (1, 1 at full resolution).
        image_size: ``(width, height)`` of the input image, which a learned matcher normalizes the
            points by; None when unknown (features built by hand).
    """

    pts: np.ndarray
    descriptors: np.ndarray
    responses: np.ndarray
    sizes: np.ndarray
    detector: str
    scale: tuple[float, float] = (1.0, 1.0)
    image_size: tuple[int, int] | None = None

    def __len__(self) -> int:
        return int(self.pts.shape[0])


def detect(
    gray: np.ndarray,
    detector: str = "orb",
    max_features: int = 4000,
    scale: float | tuple[float, float] = 1.0,
    mask: np.ndarray | None = None,
) -> Features:
    """Detect keypoints and compute descriptors on a grayscale image.

    Args:
        gray: (H, W) uint8 image.
        detector: a key of ``DETECTORS``.
        max_features: feature budget (the strongest are kept).
        scale: the factor ``gray`` was resized by from the input image, one number or ``(sx, sy)``;
            keypoints are mapped back to input pixels with the pixel-centre convention
            ``x = (x' + 0.5) / sx - 0.5`` (and likewise y).
        mask: optional (H, W) uint8 of ``gray``'s shape; keypoints only where it is non-zero
            (``epipolar.io.masks.working_mask`` scales an input-resolution mask).

    Returns:
        Features with coordinates in input-image pixels.
    """
    if detector not in DETECTORS:
        raise InputError(f"detector: expected one of {sorted(DETECTORS)}, got {detector!r}")
    if gray.ndim != 2 or gray.dtype != np.uint8:
        raise InputError(f"gray: expected a (H, W) uint8 image, got {gray.shape} {gray.dtype}")
    if mask is not None and (mask.shape != gray.shape or mask.dtype != np.uint8):
        expected = f"a {gray.shape} uint8 array like gray"
        raise InputError(f"mask: expected {expected}, got {mask.shape} {mask.dtype}")
    spec = DETECTORS[detector]
    if spec.learned is not None:
        from epipolar.learned import require

        require(f"detector={detector!r}")
    sx, sy = (scale, scale) if np.isscalar(scale) else scale
    # working_gray rounds each side of the input times its scale, so this recovers the input size.
    image_size = (round(gray.shape[1] / sx), round(gray.shape[0] / sy))
    if min(gray.shape) < 2:  # OpenCV's pyramids assert on 1-pixel-thin images; nothing to detect there
        return _no_features(detector, image_size)
    if spec.learned is not None:
        pts, descriptors, responses, sizes = _detect_learned(gray, detector, max_features, mask)
    else:
        try:
            keypoints, descriptors = spec.create(max_features).detectAndCompute(gray, mask)
        except cv2.error as exc:
            raise BackendError(f"{detector} detection failed in OpenCV: {exc.err}") from None
        if descriptors is None or len(keypoints) == 0:
            return _no_features(detector, image_size)
        pts = np.array([kp.pt for kp in keypoints], dtype=np.float64)
        responses = np.array([kp.response for kp in keypoints], dtype=np.float64)
        sizes = np.array([kp.size for kp in keypoints], dtype=np.float64)
    if len(pts) > max_features:  # AKAZE ignores the budget
        keep = np.argsort(-responses, kind="stable")[:max_features]
        pts, descriptors, responses, sizes = pts[keep], descriptors[keep], responses[keep], sizes[keep]
    if (sx, sy) != (1.0, 1.0):
        pts = (pts + 0.5) / np.array([sx, sy]) - 0.5
        sizes = sizes / np.sqrt(sx * sy)
    return Features(pts, descriptors, responses, sizes, detector, (float(sx), float(sy)), image_size)


def _detect_learned(gray: np.ndarray, detector: str, max_features: int, mask: np.ndarray | None = None):
    # Each learned detector's code is the module of its name: epipolar.learned.xfeat, .aliked.
    module = importlib.import_module(f"epipolar.learned.{detector}")
    pts, descriptors, scores = module.detect(gray, max_features)
    if mask is not None:  # the networks take no mask: drop their keypoints where the mask is zero
        col = np.clip(np.rint(pts[:, 0]).astype(int), 0, gray.shape[1] - 1)
        row = np.clip(np.rint(pts[:, 1]).astype(int), 0, gray.shape[0] - 1)
        keep = mask[row, col] > 0
        pts, descriptors, scores = pts[keep], descriptors[keep], scores[keep]
    return pts, descriptors, scores, np.full(len(pts), np.nan)


def _no_features(detector: str, image_size: tuple[int, int] | None = None) -> Features:
    spec = DETECTORS[detector]
    binary = spec.norm == cv2.NORM_HAMMING
    width = spec.descriptor_size or (32 if binary else 128)
    descriptors = np.zeros((0, width), np.uint8 if binary else np.float32)
    return Features(np.zeros((0, 2)), descriptors, np.zeros(0), np.zeros(0), detector, image_size=image_size)


def match(
    features1: Features,
    features2: Features,
    ratio: float | None = 0.8,
    cross_check: bool = False,
    top_k: int | None = None,
) -> Matches:
    """Match descriptors by brute force with Lowe's ratio test and optional mutual check.

    Learned features (``"xfeat"``, ``"aliked"``) are matched by their learned matcher instead
    (LightGlue, whose assignment is already mutual and confidence-filtered): ``ratio`` and
    ``cross_check`` do not apply to them, ``distances`` are 1 - confidence and ``ratios`` NaN.

    Args:
        features1, features2: keypoints of image 1 and image 2 (same detector).
        ratio: keep a match when best / second-best distance < ratio (Lowe 2004 uses 0.8);
            None disables the test.
        cross_check: also require the match to be the best one from image 2 back to image 1.
        top_k: keep at most this many matches, smallest descriptor distance first, before RANSAC.

    Returns:
        Matches with ``ratios`` filled and ``counts`` for every stage.
    """
    if features1.detector != features2.detector:
        raise InputError(
            f"features2: expected the same detector as features1 ({features1.detector!r}), "
            f"got {features2.detector!r}"
        )
    if DETECTORS[features1.detector].learned is not None:
        return _match_learned(features1, features2, top_k)
    norm = DETECTORS[features1.detector].norm
    counts = {"keypoints1": len(features1), "keypoints2": len(features2)}
    matcher_name = "bf" + ("+ratio" if ratio else "") + ("+cross" if cross_check else "")
    if len(features1) < 2 or len(features2) < 2:
        counts.update(candidates=0, after_ratio=0, after_cross_check=0, duplicates_removed=0, matches=0)
        return _matches(
            features1, features2, np.zeros((0, 2), np.int64), np.zeros(0), np.zeros(0), matcher_name, counts
        )
    exact = norm == cv2.NORM_L2 and exact_in_float32(features1.descriptors, features2.descriptors)
    if exact:
        query, train, best, second, best_back = integer_l2_neighbours(
            features1.descriptors, features2.descriptors, mutual=cross_check
        )
    else:
        query, train, best, second = _bf_neighbours(features1, features2, norm)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratios = np.where(second > 0, best / second, 1.0)
    counts["candidates"] = int(query.size)
    keep = ratios < ratio if ratio else np.ones(query.size, dtype=bool)
    counts["after_ratio"] = int(np.count_nonzero(keep))
    if cross_check:
        if not exact:
            best_back = _bf_back(features1, features2, norm)
        keep &= best_back[train] == query
    counts["after_cross_check"] = int(np.count_nonzero(keep))
    order = np.flatnonzero(keep)
    order = order[np.argsort(best[order], kind="stable")]
    # SIFT (and AKAZE) put several keypoints at one spot with different orientations; their matches
    # repeat one correspondence and would count as independent evidence. Keep the best of each.
    order = order[first_occurrences(features1.pts[query[order]], features2.pts[train[order]])]
    if DETECTORS[features1.detector].simulated_views:
        radius = REDUNDANT_WORKING_PX / working_scale(features1.scale, features2.scale)
        order = order[isolated_first(features1.pts[query[order]], features2.pts[train[order]], radius)]
    counts["duplicates_removed"] = counts["after_cross_check"] - int(order.size)
    if top_k is not None:
        order = order[:top_k]
    counts["matches"] = int(order.size)
    indices = np.stack([query[order], train[order]], axis=1) if order.size else np.zeros((0, 2), np.int64)
    return _matches(features1, features2, indices, best[order], ratios[order], matcher_name, counts)


def _bf_neighbours(features1: Features, features2: Features, norm: int):
    """OpenCV brute force: query and train index, best and second-best distance of each query row."""
    try:
        matcher = cv2.BFMatcher(norm, crossCheck=False)
        knn = matcher.knnMatch(features1.descriptors, features2.descriptors, k=2)
    except cv2.error as exc:
        raise BackendError(f"descriptor matching failed in OpenCV: {exc.err}") from None
    pairs = [m for m in knn if len(m) == 2]
    query = np.array([m[0].queryIdx for m in pairs], dtype=np.int64)
    train = np.array([m[0].trainIdx for m in pairs], dtype=np.int64)
    best = np.array([m[0].distance for m in pairs], dtype=np.float64)
    second = np.array([m[1].distance for m in pairs], dtype=np.float64)
    return query, train, best, second


def _bf_back(features1: Features, features2: Features, norm: int) -> np.ndarray:
    """(K2,) index of the nearest descriptor of image 1 for each of image 2 (OpenCV brute force)."""
    try:
        back = cv2.BFMatcher(norm, crossCheck=False).match(features2.descriptors, features1.descriptors)
    except cv2.error as exc:
        raise BackendError(f"descriptor matching failed in OpenCV: {exc.err}") from None
    best_back = np.full(len(features2), -1, dtype=np.int64)
    for m in back:
        best_back[m.queryIdx] = m.trainIdx
    return best_back


#: float32 represents every integer below 2**24 exactly.
_FLOAT32_EXACT = 2**24
#: Rows of the distance matrix computed at once (about 16 MB of float32), whatever the feature count.
_BLOCK_ELEMENTS = 2**22


def exact_in_float32(d1: np.ndarray, d2: np.ndarray) -> bool:
    """Whether ``|a|^2 + |b|^2 - 2 a.b`` of these float32 descriptors is computed without rounding.

    True when every value is an integer (OpenCV's SIFT stores its descriptors as integers 0...255 in
    float32) and every squared norm is below 2**23: each product and partial sum is then an integer
    below 2**24, exact in float32 in any summation order, so the squared distances are exactly those
    of brute force.
    """
    if d1.dtype != np.float32 or d2.dtype != np.float32 or d1.ndim != 2 or d2.ndim != 2:
        return False
    if not (np.array_equal(d1, np.rint(d1)) and np.array_equal(d2, np.rint(d2))):
        return False
    largest = max(float(np.max(np.einsum("ij,ij->i", d, d), initial=0.0)) for d in (d1, d2))
    return largest < _FLOAT32_EXACT / 2


def integer_l2_neighbours(d1: np.ndarray, d2: np.ndarray, mutual: bool = False):
    """Brute-force L2 nearest and second-nearest neighbours by matrix products (GEMM), for descriptors
    that ``exact_in_float32`` accepts: the same distances as ``cv2.BFMatcher(NORM_L2)``, from one
    GEMM per block of rows instead of a pairwise loop.

    Args:
        d1: (K1, D) float32 query descriptors; d2: (K2, D) float32, K2 >= 2.
        mutual: also find each train row's nearest query row (else ``back`` is None).

    Returns:
        ``(query (K1,), train (K1,), best (K1,), second (K1,), back (K2,))``: each query row's nearest
        train row, the L2 distances to its nearest and second-nearest, and for each train row its
        nearest query row (for the mutual check). Ties go to the lower index.
    """
    n1, n2 = len(d1), len(d2)
    norms1, norms2 = np.einsum("ij,ij->i", d1, d1), np.einsum("ij,ij->i", d2, d2)
    train = np.empty(n1, np.int64)
    best, second = np.empty(n1, np.float32), np.empty(n1, np.float32)
    back_value = np.full(n2, np.inf, np.float32)
    back = np.zeros(n2, np.int64)
    step = max(1, _BLOCK_ELEMENTS // n2)
    for start in range(0, n1, step):
        stop = min(start + step, n1)
        # |b|^2 - 2 a.b: the row's own |a|^2 does not change which column is nearest, added below.
        # OpenCV's GEMM, on the thread pool detection uses (not a second one of the BLAS).
        sq = cv2.gemm(np.ascontiguousarray(d1[start:stop]), d2, -2.0, None, 0.0, flags=cv2.GEMM_2_T)
        sq += norms2
        if mutual:
            sq += norms1[start:stop, None]
        rows = np.arange(stop - start)
        if mutual:  # column minima first, before the row minima are masked out below
            column = np.argmin(sq, axis=0)
            value = sq[column, np.arange(n2)]
            closer = value < back_value
            back_value[closer], back[closer] = value[closer], column[closer] + start
        nearest = np.argmin(sq, axis=1)
        train[start:stop], best[start:stop] = nearest, sq[rows, nearest]
        sq[rows, nearest] = np.inf
        second[start:stop] = sq[rows, np.argmin(sq, axis=1)]
        if not mutual:
            best[start:stop] += norms1[start:stop]
            second[start:stop] += norms1[start:stop]
    # The exact squared distances are non-negative integers; the square root is rounded like OpenCV's.
    best, second = np.sqrt(np.maximum(best, 0.0)), np.sqrt(np.maximum(second, 0.0))
    query = np.arange(n1, dtype=np.int64)
    return query, train, best.astype(np.float64), second.astype(np.float64), back if mutual else None


def _match_learned(features1: Features, features2: Features, top_k: int | None) -> Matches:
    from epipolar.learned import require
    from epipolar.learned.lightglue import match as lightglue_match

    require(f"detector={features1.detector!r}")
    matcher_name = DETECTORS[features1.detector].learned
    for name, f in (("features1", features1), ("features2", features2)):
        if f.image_size is None and len(f):
            raise InputError(f"{name}: expected the image size (width, height) for {matcher_name}, got None")
    indices, scores = lightglue_match(
        features1.pts, features1.descriptors, features1.image_size,
        features2.pts, features2.descriptors, features2.image_size, features1.detector,
    )  # fmt: skip
    counts = {"keypoints1": len(features1), "keypoints2": len(features2), "candidates": int(len(indices))}
    if top_k is not None:
        indices, scores = indices[:top_k], scores[:top_k]
    counts["matches"] = int(len(indices))
    ratios = np.full(len(indices), np.nan)
    return _matches(features1, features2, indices, 1.0 - scores, ratios, matcher_name, counts)


def first_occurrences(pts1: np.ndarray, pts2: np.ndarray) -> np.ndarray:
    """Sorted indices of the first row of each distinct correspondence ``(pts1[i], pts2[i])``, shape (M,)."""
    if len(pts1) == 0:
        return np.zeros(0, dtype=np.int64)
    _, first = np.unique(np.hstack([pts1, pts2]), axis=0, return_index=True)
    return np.sort(first)


#: Matches of simulated views closer than this (working pixels) to a better one in both images repeat
#: it: ASIFT's redundancy radius (Morel & Yu 2009; Yu & Morel, IPOL 2011: sqrt(2) px).
REDUNDANT_WORKING_PX = float(np.sqrt(2.0))


def isolated_first(pts1: np.ndarray, pts2: np.ndarray, radius: float) -> np.ndarray:
    """Sorted indices of the rows that no earlier kept row lies within ``radius`` of in both images.

    Rows come best first (the caller's order): each kept row stands for the later ones around it,
    one correspondence counted once however many simulated views found it. Shapes (M, 2) -> (K,).
    """
    if len(pts1) == 0:
        return np.zeros(0, dtype=np.int64)
    from scipy.spatial import cKDTree

    near = cKDTree(pts1).query_ball_point(pts1, radius)
    kept = np.zeros(len(pts1), dtype=bool)
    for i, around in enumerate(near):
        earlier = [j for j in around if j < i and kept[j]]
        kept[i] = not earlier or bool(np.all(np.linalg.norm(pts2[earlier] - pts2[i], axis=1) > radius))
    return np.flatnonzero(kept)


def _matches(features1, features2, indices, distances, ratios, matcher_name, counts) -> Matches:
    return Matches(
        pts1=features1.pts[indices[:, 0]] if len(indices) else np.zeros((0, 2)),
        pts2=features2.pts[indices[:, 1]] if len(indices) else np.zeros((0, 2)),
        indices=indices,
        distances=distances,
        ratios=ratios,
        detector=features1.detector,
        matcher=matcher_name,
        counts=counts,
        working_scale=working_scale(features1.scale, features2.scale),
    )


def working_scale(scale1: tuple[float, float], scale2: tuple[float, float]) -> float:
    """Pixels of the working images per input pixel, one number for the pair: the geometric mean of
    both images' axis scales (a Sampson distance mixes both images' pixels)."""
    return float(np.prod([*scale1, *scale2]) ** 0.25)
