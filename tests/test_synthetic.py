"""Tests of epipolar.synthetic: the ground truth of a scene must be exact."""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pytest

from epipolar import synthetic
from epipolar.errors import InputError
from epipolar.geometry import (
    epipoles,
    essential_from_fundamental,
    normalize_up_to_scale,
    rotation_error_deg,
    sampson_distance,
    skew,
)
from epipolar.synthetic import SyntheticScene, make_scene


def project(K: np.ndarray, X: np.ndarray) -> np.ndarray:
    x = X @ K.T
    return x[:, :2] / x[:, 2:3]


def apply_h(H: np.ndarray, pts: np.ndarray) -> np.ndarray:
    return project(H, np.column_stack([pts, np.ones(len(pts))]))


def inside(pts: np.ndarray, size: tuple[int, int]) -> np.ndarray:
    w, h = size
    return (pts[:, 0] >= 0) & (pts[:, 0] <= w - 1) & (pts[:, 1] >= 0) & (pts[:, 1] <= h - 1)


def test_same_seed_same_scene():
    a = make_scene(3, n_points=50, noise_px=0.5, outlier_ratio=0.2)
    b = make_scene(3, n_points=50, noise_px=0.5, outlier_ratio=0.2)
    c = make_scene(4, n_points=50, noise_px=0.5, outlier_ratio=0.2)
    for field in dataclasses.fields(SyntheticScene):
        va, vb = getattr(a, field.name), getattr(b, field.name)
        if isinstance(va, np.ndarray):
            np.testing.assert_array_equal(va, vb)
        else:
            assert va == vb
    assert not np.allclose(a.pts1, c.pts1)


def test_shapes_and_ground_truth():
    scene = make_scene(0, n_points=120, image_size=(640, 480), focal=500.0)
    assert scene.pts1.shape == scene.pts2.shape == (120, 2)
    assert scene.points3d.shape == (120, 3) and scene.is_inlier.shape == (120,)
    assert scene.is_inlier.dtype == bool and scene.is_inlier.all()
    assert scene.image_size == (640, 480) and scene.baseline == 1.0 and scene.H is None
    for K in (scene.K1, scene.K2):
        assert K[0, 0] == K[1, 1] == 500.0 and K[0, 1] == 0.0
        assert abs(K[0, 2] - 319.5) <= 0.02 * 640 and abs(K[1, 2] - 239.5) <= 0.02 * 480
    np.testing.assert_allclose(scene.R @ scene.R.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(scene.R) == pytest.approx(1.0)
    assert rotation_error_deg(scene.R, np.eye(3)) == pytest.approx(10.0)
    assert np.linalg.norm(scene.t) == pytest.approx(1.0)
    # Not a degenerate motion: the camera moves sideways as well as along the axis.
    c2 = -scene.R.T @ scene.t
    assert 0.2 < np.hypot(c2[0], c2[1]) < 0.99


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_points_visible_and_consistent(seed):
    scene = make_scene(seed, n_points=100, depth_range=(3.0, 9.0), focal2=650.0)
    X2 = scene.points3d @ scene.R.T + scene.baseline * scene.t
    assert np.all((scene.points3d[:, 2] >= 3.0) & (scene.points3d[:, 2] <= 9.0))
    assert np.all(X2[:, 2] > 0)
    np.testing.assert_allclose(scene.pts1, project(scene.K1, scene.points3d), atol=1e-9)
    np.testing.assert_allclose(scene.pts2, project(scene.K2, X2), atol=1e-9)
    assert inside(scene.pts1, scene.image_size).all() and inside(scene.pts2, scene.image_size).all()
    assert scene.K2[0, 0] == 650.0
    assert sampson_distance(scene.F, scene.pts1, scene.pts2).max() < 1e-6
    assert np.linalg.norm(scene.F) == pytest.approx(1.0) and np.linalg.norm(scene.E) == pytest.approx(1.0)
    np.testing.assert_allclose(scene.E, normalize_up_to_scale(skew(scene.t) @ scene.R), atol=1e-15)
    E_from_F = essential_from_fundamental(scene.F, scene.K1, scene.K2)
    assert min(np.abs(E_from_F - scene.E).max(), np.abs(E_from_F + scene.E).max()) < 1e-12


def test_noise_level():
    clean = make_scene(5, n_points=2000)
    noisy = make_scene(5, n_points=2000, noise_px=1.5)
    np.testing.assert_array_equal(clean.points3d, noisy.points3d)  # noise is drawn after the geometry
    np.testing.assert_array_equal(make_scene(5, n_points=2000, outlier_ratio=0.4).points3d, clean.points3d)
    for a, b in ((clean.pts1, noisy.pts1), (clean.pts2, noisy.pts2)):
        assert np.std(b - a) == pytest.approx(1.5, rel=0.05)
        assert abs(np.mean(b - a)) < 0.1


@pytest.mark.parametrize("planar", [False, True])
def test_outliers_are_exact(planar):
    scene = make_scene(6, n_points=200, noise_px=0.5, outlier_ratio=0.3, planar=planar)
    assert np.count_nonzero(~scene.is_inlier) == 60
    d = sampson_distance(scene.F, scene.pts1, scene.pts2)
    assert d[~scene.is_inlier].min() > 10.0
    assert d[scene.is_inlier].max() < 5 * 0.5
    assert inside(scene.pts2[~scene.is_inlier], scene.image_size).all()
    # Outlier pts1 stay the noise-free projection of their 3D point.
    np.testing.assert_allclose(
        scene.pts1[~scene.is_inlier], project(scene.K1, scene.points3d[~scene.is_inlier]), atol=1e-9
    )
    if planar:
        transfer = np.linalg.norm(apply_h(scene.H, scene.pts1) - scene.pts2, axis=1)
        assert transfer[~scene.is_inlier].min() > 10.0


def test_outliers_with_the_epipole_in_the_image(monkeypatch):
    # Seed 5 moves forward (epipole near (280, 316) in image 1); near the epipole no pixel of image 2 is
    # 10 px from the epipolar geometry, so such rows stay inliers and other rows take their place.
    scene = make_scene(5, n_points=2000, outlier_ratio=0.4)
    e1, _ = epipoles(scene.F)
    assert inside((e1[:2] / e1[2])[None], scene.image_size).all()
    assert np.count_nonzero(~scene.is_inlier) == 800
    assert sampson_distance(scene.F, scene.pts1, scene.pts2)[~scene.is_inlier].min() > 10.0
    # This scene does draw such a row first: without the exchange it cannot be built.
    monkeypatch.setattr(synthetic, "_MAX_FAILURES_PER_ROW", 10**9)
    with pytest.raises(InputError, match="cannot place"):
        make_scene(5, n_points=2000, outlier_ratio=0.4)


def test_all_outliers():
    scene = make_scene(7, n_points=20, outlier_ratio=1.0)
    assert not scene.is_inlier.any()
    assert sampson_distance(scene.F, scene.pts1, scene.pts2).min() > 10.0


@pytest.mark.parametrize("seed", [0, 1])
def test_planar_scene(seed):
    scene = make_scene(seed, n_points=150, planar=True)
    centred = scene.points3d - scene.points3d.mean(axis=0)
    s = np.linalg.svd(centred, compute_uv=False)
    assert s[2] < 1e-9 * s[0]
    np.testing.assert_allclose(apply_h(scene.H, scene.pts1), scene.pts2, atol=1e-8)
    assert np.linalg.norm(scene.H) == pytest.approx(1.0)
    assert sampson_distance(scene.F, scene.pts1, scene.pts2).max() < 1e-6
    assert np.all((scene.points3d[:, 2] >= 4.0) & (scene.points3d[:, 2] <= 12.0))


def test_pure_rotation_scene():
    scene = make_scene(8, n_points=100, pure_rotation=True, outlier_ratio=0.2, baseline=3.0)
    assert scene.baseline == 0.0
    assert np.linalg.norm(scene.t) == pytest.approx(1.0)
    np.testing.assert_array_equal(scene.F, 0.0)
    np.testing.assert_array_equal(scene.E, 0.0)
    H_inf = normalize_up_to_scale(scene.K2 @ scene.R @ np.linalg.inv(scene.K1))
    np.testing.assert_allclose(scene.H, H_inf)
    transfer = np.linalg.norm(apply_h(scene.H, scene.pts1) - scene.pts2, axis=1)
    assert transfer[scene.is_inlier].max() < 1e-8
    assert transfer[~scene.is_inlier].min() > 10.0


def test_no_warnings():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        make_scene(9, n_points=50, planar=True, outlier_ratio=0.5, noise_px=1.0)
        make_scene(9, n_points=50, pure_rotation=True, outlier_ratio=0.5)


def test_impossible_overlap_raises():
    # Seed 2 draws a rotation axis far from the optical axis: turned by 180 deg, camera 2 looks backwards.
    with pytest.raises(InputError, match="common scene"):
        make_scene(2, n_points=10, rotation_deg=180.0)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"n_points": 0},
        {"n_points": 2.5},
        {"n_points": True},
        {"noise_px": -1.0},
        {"noise_px": float("nan")},
        {"outlier_ratio": 1.5},
        {"rotation_deg": float("inf")},
        {"baseline": 0.0},
        {"depth_range": (5.0, 5.0)},
        {"depth_range": (-1.0, 5.0)},
        {"depth_range": (1.0, 2.0, 3.0)},
        {"image_size": (640,)},
        {"image_size": (640.5, 480)},
        {"focal": 0.0},
        {"focal2": -100.0},
    ],
)
def test_bad_arguments(kwargs):
    with pytest.raises(InputError):
        make_scene(0, **kwargs)
