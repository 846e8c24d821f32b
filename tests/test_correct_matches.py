"""epipolar.correct_matches (Hartley-Sturm optimal correction) and triangulating with it."""

from __future__ import annotations

import numpy as np
import pytest

import epipolar
from epipolar.errors import InputError
from epipolar.estimation.pose_recovery import recover_pose
from epipolar.geometry import to_homogeneous
from epipolar.synthetic import make_scene


def _relative_residual(F, pts1, pts2) -> np.ndarray:
    x1, x2 = to_homogeneous(pts1), to_homogeneous(pts2)
    Fx1 = x1 @ F.T
    return np.abs(np.sum(x2 * Fx1, axis=1)) / (np.linalg.norm(x2, axis=1) * np.linalg.norm(Fx1, axis=1))


@pytest.mark.parametrize("noise", [0.5, 1.0, 3.0])
def test_corrected_points_satisfy_f_and_move_at_most_the_noise(noise):
    clean = make_scene(4, n_points=300)
    noisy = make_scene(4, n_points=300, noise_px=noise)
    F = noisy.F / np.linalg.norm(noisy.F)
    c1, c2 = epipolar.correct_matches(noisy.F, noisy.pts1, noisy.pts2)
    assert _relative_residual(F, c1, c2).max() < 1e-6
    assert _relative_residual(F, noisy.pts1, noisy.pts2).max() > 1e-5  # the noisy ones do not
    # The true pair satisfies F, so the optimal correction moves each match no further than the noise.
    moved = np.hypot(np.linalg.norm(c1 - noisy.pts1, axis=1), np.linalg.norm(c2 - noisy.pts2, axis=1))
    noise_norm = np.hypot(
        np.linalg.norm(clean.pts1 - noisy.pts1, axis=1), np.linalg.norm(clean.pts2 - noisy.pts2, axis=1)
    )
    assert np.all(moved <= noise_norm + 1e-6)


def test_exact_matches_do_not_move_and_empty_input():
    scene = make_scene(1, n_points=50)
    c1, c2 = epipolar.correct_matches(scene.F, scene.pts1, scene.pts2)
    assert np.abs(c1 - scene.pts1).max() < 1e-6 and np.abs(c2 - scene.pts2).max() < 1e-6
    e1, e2 = epipolar.correct_matches(scene.F, np.zeros((0, 2)), np.zeros((0, 2)))
    assert e1.shape == e2.shape == (0, 2)


def test_bad_input_is_refused():
    scene = make_scene(1, n_points=10)
    with pytest.raises(InputError, match="F: expected shape"):
        epipolar.correct_matches(np.eye(2), scene.pts1, scene.pts2)
    with pytest.raises(InputError, match="all zeros"):
        epipolar.correct_matches(np.zeros((3, 3)), scene.pts1, scene.pts2)
    with pytest.raises(InputError, match="same number"):
        epipolar.correct_matches(scene.F, scene.pts1, scene.pts2[:5])
    with pytest.raises(InputError, match="finite"):
        epipolar.correct_matches(scene.F, np.full((3, 2), np.nan), np.zeros((3, 2)))


def test_triangulation_with_correction_lies_on_exact_rays():
    scene = make_scene(2, n_points=200, noise_px=1.0)
    blank = np.zeros((768, 1024), np.uint8)
    plain = epipolar.analyze(blank, blank, scene.K1, scene.K2, matches=(scene.pts1, scene.pts2))
    fit = plain.models["E"]
    camera1, camera2 = epipolar.Camera(scene.K1), epipolar.Camera(scene.K2)
    corrected = recover_pose(fit, scene.pts1, scene.pts2, camera1, camera2, correct=True)
    assert np.allclose(corrected.R, plain.pose.R) and np.allclose(corrected.t, plain.pose.t)
    # The corrected rays intersect: each point projects exactly onto its corrected pixels in both views.
    F = epipolar.geometry.fundamental_from_pose(corrected.R, corrected.t, scene.K1, scene.K2)
    rows = corrected.point_indices
    c1, c2 = epipolar.correct_matches(F, scene.pts1[rows], scene.pts2[rows])
    X = corrected.points3d
    X2 = X @ corrected.R.T + corrected.t
    p1 = (X[:, :2] / X[:, 2:]) * np.diag(scene.K1)[:2] + scene.K1[:2, 2]
    p2 = (X2[:, :2] / X2[:, 2:]) * np.diag(scene.K2)[:2] + scene.K2[:2, 2]
    assert np.abs(p1 - c1).max() < 1e-6 and np.abs(p2 - c2).max() < 1e-6
    Xp = plain.pose.points3d  # the plain DLT point does not reproject onto the noisy pixels
    q1 = (Xp[:, :2] / Xp[:, 2:]) * np.diag(scene.K1)[:2] + scene.K1[:2, 2]
    assert np.abs(q1 - scene.pts1[rows]).max() > 0.1
    option = epipolar.analyze(
        blank, blank, scene.K1, scene.K2, matches=(scene.pts1, scene.pts2), correct_matches=True
    )
    assert np.allclose(option.pose.points3d, corrected.points3d)
    assert not np.allclose(option.pose.points3d, plain.pose.points3d)
