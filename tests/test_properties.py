"""Property-based tests (hypothesis) of the geometry core: invariances, round trips, hostile arrays.

Each property is checked on scenes drawn from ``make_scene`` with a hypothesis-chosen seed and pose, so a
failure prints a reproducible seed. Hostile arrays (NaN, inf, huge, empty, wrong dtype or shape) must
raise ``InputError`` and nothing else.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from epipolar.errors import InputError
from epipolar.geometry import epipolar as epi
from epipolar.geometry import homography as hom
from epipolar.geometry import pose as gpose
from epipolar.geometry import solvers
from epipolar.synthetic import make_scene

PROPERTY_SETTINGS = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])

scene_seeds = st.integers(min_value=0, max_value=2**31 - 1)
rotations = st.floats(min_value=1.0, max_value=30.0)


def _scene(seed: int, rotation_deg: float, **kwargs):
    return make_scene(seed, n_points=60, rotation_deg=rotation_deg, **kwargs)


def _same_up_to_scale(A: np.ndarray, B: np.ndarray, atol: float = 1e-8) -> bool:
    a, b = epi.normalize_up_to_scale(A), epi.normalize_up_to_scale(B)
    return bool(np.allclose(a, b, atol=atol) or np.allclose(a, -b, atol=atol))


@PROPERTY_SETTINGS
@given(seed=scene_seeds, rotation=rotations, scale=st.floats(min_value=1e-6, max_value=1e6))
def test_sampson_distance_ignores_the_scale_of_F(seed, rotation, scale):
    scene = _scene(seed, rotation, noise_px=1.0)
    base = epi.sampson_distance(scene.F, scene.pts1, scene.pts2)
    for factor in (scale, -scale):
        np.testing.assert_allclose(
            epi.sampson_distance(factor * scene.F, scene.pts1, scene.pts2), base, rtol=1e-7, atol=1e-9
        )


@PROPERTY_SETTINGS
@given(seed=scene_seeds, rotation=rotations, order_seed=st.integers(0, 2**32 - 1))
def test_residuals_follow_the_point_order(seed, rotation, order_seed):
    scene = _scene(seed, rotation, noise_px=0.5, outlier_ratio=0.2)
    order = np.random.default_rng(order_seed).permutation(len(scene.pts1))
    for distance in (epi.sampson_distance, epi.symmetric_epipolar_distance):
        base = distance(scene.F, scene.pts1, scene.pts2)
        permuted = distance(scene.F, scene.pts1[order], scene.pts2[order])
        np.testing.assert_allclose(permuted, base[order], rtol=1e-12, atol=1e-12)


@PROPERTY_SETTINGS
@given(seed=scene_seeds, rotation=rotations)
def test_swapping_the_images_transposes_F(seed, rotation):
    scene = _scene(seed, rotation, noise_px=1.0, outlier_ratio=0.1)
    forward = epi.sampson_distance(scene.F, scene.pts1, scene.pts2)
    backward = epi.sampson_distance(scene.F.T, scene.pts2, scene.pts1)
    np.testing.assert_allclose(backward, forward, rtol=1e-9, atol=1e-9)
    # The epipoles swap with the images too.
    e1, e2 = epi.epipoles(scene.F)
    f1, f2 = epi.epipoles(scene.F.T)
    assert _same_up_to_scale(np.outer(e1, e1), np.outer(f2, f2), atol=1e-6)
    assert _same_up_to_scale(np.outer(e2, e2), np.outer(f1, f1), atol=1e-6)


@PROPERTY_SETTINGS
@given(seed=scene_seeds, rotation=rotations)
def test_eight_point_is_exact_and_order_free_on_clean_data(seed, rotation):
    scene = _scene(seed, rotation)
    F = solvers.eight_point(scene.pts1, scene.pts2)
    assert np.max(epi.sampson_distance(F, scene.pts1, scene.pts2)) < 1e-6
    order = np.random.default_rng(seed).permutation(len(scene.pts1))
    assert _same_up_to_scale(solvers.eight_point(scene.pts1[order], scene.pts2[order]), F, atol=1e-6)
    assert _same_up_to_scale(F, scene.F, atol=1e-6)


@PROPERTY_SETTINGS
@given(seed=scene_seeds, rotation=st.floats(1.0, 8.0), f1=st.floats(300, 1500), f2=st.floats(300, 1500))
def test_F_to_E_to_F_round_trip(seed, rotation, f1, f2):
    scene = make_scene(seed, n_points=20, rotation_deg=rotation, focal=f1, focal2=f2)
    E = epi.essential_from_fundamental(scene.F, scene.K1, scene.K2)
    assert _same_up_to_scale(epi.fundamental_from_essential(E, scene.K1, scene.K2), scene.F, atol=1e-9)
    assert _same_up_to_scale(E, epi.essential_from_pose(scene.R, scene.t), atol=1e-9)


@PROPERTY_SETTINGS
@given(seed=scene_seeds, rotation=rotations)
def test_decomposing_E_recovers_the_pose_it_was_composed_from(seed, rotation):
    scene = _scene(seed, rotation)
    E = epi.essential_from_pose(scene.R, scene.t)
    candidates = gpose.decompose_essential(E)
    assert len(candidates) == 4
    errors = [gpose.pose_error_deg(R, t, scene.R, scene.t) for R, t in candidates]
    assert min(errors) < 1e-6
    # Every candidate composes back to the same E (up to sign and scale).
    for R, t in candidates:
        assert _same_up_to_scale(epi.essential_from_pose(R, t), E, atol=1e-9)


@PROPERTY_SETTINGS
@given(seed=scene_seeds, rotation=rotations)
def test_points_lie_on_their_unit_epilines(seed, rotation):
    scene = _scene(seed, rotation)
    lines2 = epi.epilines_in_image2(scene.F, scene.pts1)
    lines1 = epi.epilines_in_image1(scene.F, scene.pts2)
    for lines, pts in ((lines2, scene.pts2), (lines1, scene.pts1)):
        np.testing.assert_allclose(np.hypot(lines[:, 0], lines[:, 1]), 1.0, atol=1e-12)
        assert np.max(np.abs(epi.point_line_distance(pts, lines))) < 1e-6


@PROPERTY_SETTINGS
@given(seed=scene_seeds, rotation=rotations)
def test_homography_transfer_is_exact_for_a_plane_and_symmetric(seed, rotation):
    scene = _scene(seed, rotation, planar=True)
    assert np.max(hom.transfer_distance(scene.H, scene.pts1, scene.pts2)) < 1e-6
    forward = hom.symmetric_transfer_distance(scene.H, scene.pts1, scene.pts2)
    backward = hom.symmetric_transfer_distance(np.linalg.inv(scene.H), scene.pts2, scene.pts1)
    np.testing.assert_allclose(backward, forward, atol=1e-6)


# ---- hostile arrays: InputError and nothing else -------------------------------------------------------

finite = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False, allow_infinity=False)
hostile_floats = st.one_of(
    st.just(np.nan), st.just(np.inf), st.just(-np.inf), st.floats(min_value=1e300, max_value=1e308)
)


def _hostile_points():
    """Point arrays that are wrong in one way: shape, dtype, emptiness or non-finite values."""
    wrong_shape = hnp.arrays(
        np.float64,
        st.one_of(
            st.tuples(st.integers(0, 12)),
            st.tuples(st.integers(1, 12), st.sampled_from([1, 3, 4])),
            st.tuples(st.integers(1, 4), st.integers(1, 4), st.integers(1, 3)),
        ),
        elements=finite,
    )
    non_finite = st.builds(
        lambda n, row, value: _with_value(np.ones((n, 2)), row % n, value),
        st.integers(8, 20),
        st.integers(0, 100),
        st.sampled_from([np.nan, np.inf, -np.inf]),
    )
    wrong_dtype = st.sampled_from(
        [
            np.array([["a", "b"]] * 8),
            np.array([[1 + 2j, 3 + 0j]] * 8),
            np.array([[object(), object()]] * 8, dtype=object),
            "not an array",
            None,
            [[1.0, 2.0], [3.0]],
        ]
    )
    return st.one_of(wrong_shape, non_finite, wrong_dtype)


def _with_value(array: np.ndarray, row: int, value: float) -> np.ndarray:
    array[row, row % 2] = value
    return array


@settings(max_examples=150, deadline=None)
@given(bad=_hostile_points(), which=st.sampled_from([0, 1]))
def test_hostile_points_raise_input_error_only(bad, which):
    good = np.random.default_rng(0).uniform(0, 500, size=(12, 2))
    pts = [good, good + 1.0]
    pts[which] = bad
    F = make_scene(1, n_points=8).F
    calls = [
        lambda: epi.sampson_distance(F, *pts),
        lambda: epi.symmetric_epipolar_distance(F, *pts),
        lambda: solvers.eight_point(*pts),
        lambda: hom.homography_sampson_distance(np.eye(3), *pts),
    ]
    for call in calls:
        with pytest.raises(InputError):
            call()


@settings(max_examples=100, deadline=None)
@given(
    bad=st.one_of(
        hnp.arrays(np.float64, st.sampled_from([(3,), (2, 3), (3, 4), (4, 4), (0, 3)]), elements=finite),
        st.builds(lambda v: np.full((3, 3), v), hostile_floats.filter(lambda v: not np.isfinite(v))),
        st.sampled_from(["F", None, np.array([["x"] * 3] * 3)]),
    )
)
def test_hostile_matrices_raise_input_error_only(bad):
    pts = np.random.default_rng(0).uniform(0, 500, size=(10, 2))
    K = np.array([[500.0, 0, 250], [0, 500, 250], [0, 0, 1]])
    calls = [
        lambda: epi.sampson_distance(bad, pts, pts),
        lambda: epi.epilines_in_image2(bad, pts),
        lambda: epi.enforce_rank2(bad),
        lambda: epi.essential_from_fundamental(bad, K, K),
        lambda: epi.fundamental_from_essential(np.eye(3), bad, K),
        lambda: gpose.decompose_essential(bad),
        lambda: hom.apply_homography(bad, pts),
    ]
    for call in calls:
        with pytest.raises(InputError):
            call()


@settings(max_examples=60, deadline=None)
@given(values=hnp.arrays(np.float64, (3, 3), elements=st.floats(-1e3, 1e3)))
@example(values=np.array([[5e-324, 0.0, 1.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]))  # found by this test
def test_random_finite_matrices_never_crash_the_distances(values):
    """Any finite F gives non-negative distances (inf allowed) without a NumPy floating-point error."""
    pts1 = np.random.default_rng(1).uniform(0, 640, size=(16, 2))
    pts2 = np.random.default_rng(2).uniform(0, 480, size=(16, 2))
    with np.errstate(divide="raise", invalid="raise", over="raise"):
        for distance in (epi.sampson_distance, epi.symmetric_epipolar_distance):
            d = distance(values, pts1, pts2)
            assert d.shape == (16,)
            assert np.all(np.isfinite(d) | np.isinf(d))
            assert np.all(d[np.isfinite(d)] >= 0)


# ---- the estimators ------------------------------------------------------------------------------------

ESTIMATOR_SETTINGS = settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@ESTIMATOR_SETTINGS
@given(seed=scene_seeds, rotation=st.floats(3.0, 20.0), order_seed=st.integers(0, 2**32 - 1))
def test_estimated_pose_does_not_depend_on_the_point_order(seed, rotation, order_seed):
    import epipolar

    scene = _scene(seed, rotation, outlier_ratio=0.2)
    order = np.random.default_rng(order_seed).permutation(len(scene.pts1))
    first = epipolar.estimate_pose(scene.pts1, scene.pts2, scene.K1, scene.K2)
    second = epipolar.estimate_pose(scene.pts1[order], scene.pts2[order], scene.K1, scene.K2)
    for result in (first, second):
        assert result.ok
        assert gpose.pose_error_deg(result.R, result.t, scene.R, scene.t) < 1e-3
    np.testing.assert_array_equal(second.inliers, first.inliers[order])
    np.testing.assert_array_equal(first.inliers, scene.is_inlier)


@ESTIMATOR_SETTINGS
@given(seed=scene_seeds, rotation=st.floats(3.0, 20.0))
def test_estimated_F_of_the_swapped_images_is_the_transpose(seed, rotation):
    import epipolar

    scene = _scene(seed, rotation, outlier_ratio=0.2)
    forward = epipolar.estimate_fundamental(scene.pts1, scene.pts2)
    backward = epipolar.estimate_fundamental(scene.pts2, scene.pts1)
    assert forward.ok and backward.ok
    assert _same_up_to_scale(backward.F, forward.F.T, atol=1e-5)
    np.testing.assert_array_equal(backward.inliers, forward.inliers)


@settings(max_examples=60, deadline=None)
@given(bad=_hostile_points(), which=st.sampled_from([0, 1]))
def test_hostile_points_to_the_estimators_raise_input_error_only(bad, which):
    import epipolar

    good = np.random.default_rng(0).uniform(0, 500, size=(12, 2))
    pts = [good, good + 1.0]
    pts[which] = bad
    K = np.array([[500.0, 0, 250], [0, 500, 250], [0, 0, 1]])
    with pytest.raises(InputError):
        epipolar.estimate_pose(pts[0], pts[1], K, K)
    with pytest.raises(InputError):
        epipolar.estimate_fundamental(pts[0], pts[1])


@settings(max_examples=40, deadline=None)
@given(
    K=st.one_of(
        st.builds(
            lambda f: np.array([[f, 0, 250], [0, 500, 250], [0, 0, 1.0]]), st.sampled_from([0.0, -500.0])
        ),
        st.just(np.zeros((3, 3))),
        st.just(np.full((3, 3), np.nan)),
        hnp.arrays(np.float64, st.sampled_from([(2, 2), (3,), (4, 4)]), elements=finite),
    )
)
def test_bad_intrinsics_raise_input_error_naming_K(K):
    import epipolar

    scene = make_scene(3, n_points=30)
    with pytest.raises(InputError, match="K1"):
        epipolar.estimate_pose(scene.pts1, scene.pts2, K, scene.K2)
    with pytest.raises(InputError, match="K2"):
        epipolar.estimate_pose(scene.pts1, scene.pts2, scene.K1, K)


# ------------------------------------------------------------------------------------------------
# The order of the matches (issue 12): the same matches in any order give the same verdict and pose


def _analyze_matches(scene, pts1, pts2, calibrated):
    from epipolar import analyze

    blank = np.zeros((scene.image_size[1], scene.image_size[0]), dtype=np.uint8)
    K1, K2 = (scene.K1, scene.K2) if calibrated else (None, None)
    return analyze(blank, blank, K1, K2, matches=(pts1, pts2))


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=scene_seeds,
    order_seed=scene_seeds,
    outliers=st.floats(min_value=0.0, max_value=0.5),
    planar=st.booleans(),
    calibrated=st.booleans(),
)
def test_permuting_the_matches_changes_no_verdict_and_no_pose(seed, order_seed, outliers, planar, calibrated):
    scene = make_scene(seed, n_points=150, noise_px=0.5, outlier_ratio=outliers, planar=planar)
    order = np.random.default_rng(order_seed).permutation(len(scene.pts1))
    a = _analyze_matches(scene, scene.pts1, scene.pts2, calibrated)
    b = _analyze_matches(scene, scene.pts1[order], scene.pts2[order], calibrated)
    assert (a.verdict, a.diagnosis.configuration) == (b.verdict, b.diagnosis.configuration)
    assert [r.check for r in a.diagnosis.failed] == [r.check for r in b.diagnosis.failed]
    for kind, fit in a.models.items():
        assert np.array_equal(fit.inliers[order], b.models[kind].inliers), kind
    if a.pose is not None:
        # Well under the 0.5 px noise: the same model, up to floating-point summation order.
        assert gpose.pose_error_deg(a.pose.R, a.pose.t, b.pose.R, b.pose.t) < 1e-6
