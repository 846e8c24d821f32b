"""The planar test (H against F on distinctive matches): synthetic scenes with exact answers, real pairs."""

from __future__ import annotations

import numpy as np
import pytest

from epipolar import analyze
from epipolar.config import DiagnosisOptions
from epipolar.diagnose.metrics import distinctive_mask
from epipolar.results import Matches
from epipolar.synthetic import make_scene

SIZE = (1024, 768)
BLANK = np.zeros((SIZE[1], SIZE[0]), dtype=np.uint8)
PLANAR = ("planar", "planar_or_panoramic")


def _distort(pts: np.ndarray, k1: float, focal: float) -> np.ndarray:
    """Radial (Brown) distortion about the image centre: ``c + (x - c) (1 + k1 r^2)``, r in focal units."""
    c = np.asarray(SIZE, dtype=np.float64) / 2
    q = (pts - c) / focal
    return c + (pts - c) * (1.0 + k1 * np.sum(q * q, axis=1, keepdims=True))


def _repeated_copies(pts1: np.ndarray, pts2: np.ndarray, n: int, rng: np.random.Generator):
    """``n`` wrong matches onto the copies of a facade's repeated structure: 1-3 periods of 90 px along x.

    All wrong matches are shifted along one direction, so one epipole (at infinity along x) lines them
    all up, the way F's free epipole absorbs a facade's window-to-window mismatches.
    """
    rows = rng.choice(len(pts1), size=4 * n, replace=False)
    shifted = pts2[rows] + np.c_[90.0 * rng.integers(1, 4, size=rows.size), np.zeros(rows.size)]
    inside = shifted[:, 0] < SIZE[0] - 1
    rows, shifted = rows[inside][:n], shifted[inside][:n]
    assert len(rows) == n
    return pts1[rows], shifted


def _matches(groups: list[tuple[np.ndarray, np.ndarray, tuple[float, float]]], seed: int = 0) -> Matches:
    """One-to-one SIFT-like matches whose ratio test values are drawn from each group's range."""
    rng = np.random.default_rng(seed)
    pts1 = np.vstack([g[0] for g in groups])
    pts2 = np.vstack([g[1] for g in groups])
    ratios = np.concatenate([rng.uniform(*g[2], size=len(g[0])) for g in groups])
    n = len(pts1)
    indices = np.stack([np.arange(n), np.arange(n)], axis=1)
    return Matches(pts1, pts2, indices, np.ones(n), ratios, "sift", "bf+ratio", {"matches": n})


DISTINCTIVE = (0.2, 0.65)
AMBIGUOUS = (0.72, 0.8)


def _distorted_plane(seed: int = 3):
    plane = make_scene(seed=seed, n_points=300, noise_px=0.3, planar=True)
    # About 1.6 px at the image corner: a mild wide-angle lens on both views.
    focal = float(plane.K1[0, 0])
    return plane, _distort(plane.pts1, -0.004, focal), _distort(plane.pts2, -0.004, focal)


def test_distinctive_mask_follows_the_ratio_test():
    pts, ratios = np.zeros((3, 2)), np.array([0.3, 0.71, np.nan])
    found = Matches(pts, pts, np.full((3, 2), -1), np.ones(3), ratios, "sift", "bf+ratio", {})
    assert distinctive_mask(found, DiagnosisOptions()).tolist() == [True, False, True]


def _copies_on_a_plane(ratios: tuple[float, float]):
    """analyze on a distorted plane (300 matches) plus 30 wrong matches onto copies of its repeated
    structure (the last 30 rows) whose ratio test values come from ``ratios``: (diagnosis, F fit)."""
    plane, pts1, pts2 = _distorted_plane()
    rng = np.random.default_rng(5)
    w1, w2 = _repeated_copies(pts1, pts2, 30, rng)
    result = analyze(BLANK, BLANK, matches=_matches([(pts1, pts2, DISTINCTIVE), (w1, w2, ratios)]))
    return result.diagnosis, result.models["F"]


def test_distorted_plane_with_repeated_structure_mismatches_is_planar():
    d, F = _copies_on_a_plane(AMBIGUOUS)
    # RANSAC's F lines its epipole up with the wrong matches (they are inliers H misses) ...
    assert F.ransac is not None and F.consensus.inliers[-30:].sum() >= 15
    # ... but they are coin tosses of the ratio test, and scattered onto copies they lose their
    # neighbourhood: the refitted F leaves them out. The plane is what the distinctive matches show.
    assert F.inliers[-30:].sum() < 5 and d.metrics["ambiguous_inliers"] < 5
    assert d.metrics["off_plane_inliers"] < 15 and d.metrics["h_inlier_ratio"] > 0.8
    assert d.configuration == "planar_or_panoramic" and d.verdict == "unreliable", d.reason("homography")


def test_the_same_mismatches_made_distinctive_lose_their_neighbourhood():
    # The control of the test above: past the ratio test, the F refitted on the inliers that keep
    # their neighbourhood (estimation.neighbourhood) still leaves the copies out. (Before the refit,
    # RANSAC's F counted them as 15 or more off-plane inliers and the plane read as depth.)
    d, F = _copies_on_a_plane(DISTINCTIVE)
    assert F.consensus.inliers[-30:].sum() >= 15 and not F.refit_rows[-30:].any()
    assert d.metrics["off_plane_inliers"] < 15
    assert d.configuration == "planar_or_panoramic", d.reason("homography")


@pytest.mark.parametrize(("n_off", "n_wrong"), [(20, 0), (20, 10), (40, 30)])
def test_a_modest_second_depth_layer_is_not_planar(n_off, n_wrong):
    # 300 plane points and a second depth layer of 20-40 correct matches (6-12 % of the inliers: H keeps
    # over 80 %), among ambiguous wrong matches on repeated structure: depth, not a plane.
    plane = make_scene(seed=3, n_points=300, noise_px=0.3, planar=True)
    layer = make_scene(seed=3, n_points=n_off, noise_px=0.3, depth_range=(2.0, 4.0))
    assert np.allclose(plane.R, layer.R) and np.allclose(plane.K1, layer.K1)
    groups = [(plane.pts1, plane.pts2, DISTINCTIVE), (layer.pts1, layer.pts2, DISTINCTIVE)]
    if n_wrong:
        wrong = _repeated_copies(plane.pts1, plane.pts2, n_wrong, np.random.default_rng(5))
        groups.append((*wrong, AMBIGUOUS))
    d = analyze(BLANK, BLANK, matches=_matches(groups)).diagnosis
    assert d.metrics["off_plane_inliers"] >= 15 and d.metrics["h_inlier_ratio"] > 0.8
    assert d.configuration == "uncalibrated" and d.reason("homography").passed is True, d.reason("homography")


def test_caller_matches_without_ratios_all_count():
    plane, pts1, pts2 = _distorted_plane()
    w1, w2 = _repeated_copies(pts1, pts2, 30, np.random.default_rng(5))
    d = analyze(BLANK, BLANK, matches=(np.vstack([pts1, w1]), np.vstack([pts2, w2]))).diagnosis
    assert d.metrics["ambiguous_inliers"] == 0


def _pair(folder, name):
    return [next(folder.glob(f"{name}{side}.*")) for side in "AB"]


def test_facade_with_repeated_windows_is_planar(shared_data):
    # BostonLib: F keeps ~20 window-to-window mismatches (ratio test 0.5-0.8) along the facade.
    a, b = _pair(shared_data / "homography" / "homogr", "BostonLib")
    result = analyze(a, b)
    d = result.diagnosis
    assert d.configuration in PLANAR and result.verdict != "reliable", d.reason("homography")


@pytest.mark.parametrize("name", ["corr", "booksh", "head"])
def test_kusvod2_depth_is_not_planar(shared_data, name):
    a, b = _pair(shared_data / "fundamental" / "kusvod2", name)
    d = analyze(a, b).diagnosis
    assert d.configuration not in PLANAR, d.reason("homography")


def _plane_and_layer(window: float | None, n_layer: int = 30):
    """300 plane points and ``n_layer`` correct points of a second depth layer; with ``window`` (px)
    only layer points whose image-1 position lies in a ``window`` x ``window`` square near the image
    centre (a small object in front of a facade), else the first ``n_layer`` of them, spread out."""
    plane = make_scene(seed=3, n_points=300, noise_px=0.3, planar=True)
    layer = make_scene(seed=3, n_points=3000, noise_px=0.3, depth_range=(2.0, 4.0))
    assert np.allclose(plane.R, layer.R) and np.allclose(plane.K1, layer.K1)
    rows = np.arange(len(layer.pts1))
    if window is not None:
        corner = np.asarray(SIZE) / 2 - window / 2
        inside = np.all((layer.pts1 >= corner) & (layer.pts1 < corner + window), axis=1)
        rows = rows[inside]
    rows = rows[:n_layer]
    assert len(rows) == n_layer
    groups = [(plane.pts1, plane.pts2, DISTINCTIVE), (layer.pts1[rows], layer.pts2[rows], DISTINCTIVE)]
    return plane, _matches(groups)


def test_depth_in_one_small_region_makes_an_uncalibrated_f_weak():
    # 30 off-plane points in a 120 px square (1.8 % of the image): depth is shown (the homography check
    # passes), but their parallax lines meet at a narrow angle and F is extrapolated beyond them.
    _, found = _plane_and_layer(window=120.0)
    d = analyze(BLANK, BLANK, matches=found).diagnosis
    assert d.reason("homography").passed is True and d.metrics["off_plane_inliers"] >= 15
    reason = d.reason("depth_coverage")
    assert reason.passed is False and reason.value < 0.03, reason
    assert d.configuration == "uncalibrated" and d.verdict == "weak"
    assert "depth_coverage" in [a.check for a in d.actions]


def test_depth_spread_over_the_image_fixes_the_uncalibrated_epipole():
    _, found = _plane_and_layer(window=None)
    d = analyze(BLANK, BLANK, matches=found).diagnosis
    reason = d.reason("depth_coverage")
    assert d.reason("homography").passed is True and reason.passed is True and reason.value > 0.1, reason


def test_with_k_the_plane_fixes_e_and_depth_coverage_is_skipped():
    plane, found = _plane_and_layer(window=120.0)
    d = analyze(BLANK, BLANK, plane.K1, plane.K2, matches=found).diagnosis
    assert d.reason("depth_coverage").passed is None
    assert "K" in d.reason("depth_coverage").message


def test_eiffel_depth_in_one_corner_is_not_reliable(shared_data):
    # homogr's Eiffel: at 1024 px 27 one-to-one inliers lie 14-19 px off the GT homography, all in one
    # 130 px patch near the bottom (0.6 % of the image): real depth, but too local to fix F.
    a, b = _pair(shared_data / "homography" / "homogr", "Eiffel")
    result = analyze(a, b)
    assert result.verdict != "reliable", result.diagnosis.reason("depth_coverage")


def test_depth_coverage_reads_the_hull_share_against_the_coverage_bound():
    from epipolar.diagnose.scene import depth_coverage

    opts = DiagnosisOptions()  # min_hull_area_share 0.03, the coverage check's bound
    m = {"off_plane_hull_share": 0.05, "off_plane_inliers": 20}
    assert depth_coverage(m, False, True, opts).passed is True
    assert depth_coverage({**m, "off_plane_hull_share": 0.02}, False, True, opts).passed is False
    assert depth_coverage(m, False, True, DiagnosisOptions(min_hull_area_share=0.06)).passed is False
    # Skipped: with K, on a plane (the homography check failed or did not run), without a share
    # (under three off-plane inliers, or no image sizes).
    assert depth_coverage(m, True, True, opts).passed is None
    assert depth_coverage(m, False, False, opts).passed is None
    assert depth_coverage(m, False, None, opts).passed is None
    assert depth_coverage({**m, "off_plane_hull_share": None}, False, True, opts).passed is None
