import cv2
import numpy as np
import pytest

from epipolar.errors import InputError
from epipolar.geometry import (
    apply_homography,
    homography_sampson_distance,
    symmetric_transfer_distance,
    transfer_distance,
)
from epipolar.synthetic import make_scene


def test_apply_homography_matches_opencv():
    scene = make_scene(seed=31, n_points=50, planar=True)
    expected = cv2.perspectiveTransform(scene.pts1.reshape(-1, 1, 2), scene.H).reshape(-1, 2)
    assert np.allclose(apply_homography(scene.H, scene.pts1), expected, atol=1e-9)


def test_distances_vanish_on_exact_correspondences():
    scene = make_scene(seed=32, n_points=100, planar=True)
    for distance in (transfer_distance, symmetric_transfer_distance, homography_sampson_distance):
        assert np.max(distance(scene.H, scene.pts1, scene.pts2)) < 1e-8


def test_sampson_distance_is_the_4d_geometric_distance_under_noise():
    # Gaussian noise of sigma per coordinate in both images: the 4D distance to the H variety has
    # two degrees of freedom, so its RMS is sqrt(2) sigma; the one-image transfer error is larger.
    scene = make_scene(seed=33, n_points=4000, planar=True)
    rng = np.random.default_rng(33)
    sigma = 0.5
    noisy1 = scene.pts1 + rng.normal(0, sigma, scene.pts1.shape)
    noisy2 = scene.pts2 + rng.normal(0, sigma, scene.pts2.shape)
    rms = np.sqrt(np.mean(homography_sampson_distance(scene.H, noisy1, noisy2) ** 2))
    assert rms == pytest.approx(np.sqrt(2) * sigma, rel=0.05)
    assert np.median(transfer_distance(scene.H, noisy1, noisy2)) > np.median(
        homography_sampson_distance(scene.H, noisy1, noisy2)
    )


def test_shift_in_one_image_is_found_exactly_for_a_translation():
    H = np.array([[1.0, 0, 5], [0, 1, -3], [0, 0, 1]])
    pts1 = np.array([[10.0, 20.0], [30.0, 40.0]])
    pts2 = apply_homography(H, pts1) + [[2.0, 0.0], [0.0, 0.0]]
    # Moving both points by half the offset each: 4D distance = 2 / sqrt(2).
    assert np.allclose(homography_sampson_distance(H, pts1, pts2), [np.sqrt(2), 0.0])


def test_singular_homography_gives_inf_not_warnings():
    H = np.zeros((3, 3))
    pts = np.array([[1.0, 2.0], [3.0, 4.0]])
    with np.errstate(all="raise"):
        assert np.all(np.isinf(symmetric_transfer_distance(H, pts, pts)))
        assert np.all(np.isinf(homography_sampson_distance(H, pts, pts)))


def test_bad_input():
    with pytest.raises(InputError, match="H"):
        apply_homography(np.eye(2), np.zeros((3, 2)))
    with pytest.raises(InputError, match="pts1, pts2"):
        homography_sampson_distance(np.eye(3), np.zeros((3, 2)), np.zeros((4, 2)))
