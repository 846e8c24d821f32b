"""Drawing functions: shapes, dtypes, colours at known pixels, bad input."""

import cv2
import numpy as np
import pytest

import epipolar
from epipolar.errors import ImageError, InputError
from epipolar.geometry import sampson_distance
from epipolar.viz import (
    display_model,
    draw_coverage,
    draw_disparity,
    draw_epilines,
    draw_matches,
    draw_rectified_pair,
    draw_residual_histogram,
    result_figures,
)
from epipolar.viz._common import INLIER, OUTLIER, THRESHOLD, clip_line

GREY = 128


def near(pixel, color, tol=40):
    """Anti-aliased lines blend with the background: compare within a tolerance."""
    return int(np.abs(pixel.astype(int) - np.array(color)).max()) <= tol


def grey(height, width):
    return np.full((height, width, 3), GREY, dtype=np.uint8)


# F of a rectified pair (pure x translation): l2 = F x1 is the row y = y1.
F_RECTIFIED = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])


@pytest.fixture(scope="module")
def analyzed(rendered_pair):
    result = epipolar.analyze(rendered_pair.image1, rendered_pair.image2, rendered_pair.K)
    return result, rendered_pair


def test_draw_matches_shape_and_colours_at_the_points():
    left, right = grey(60, 100), grey(80, 120)
    pts1 = np.array([[20.0, 30.0], [70.0, 10.0]])
    pts2 = np.array([[40.0, 50.0], [90.0, 70.0]])
    out = draw_matches(left, right, pts1, pts2, np.array([True, False]), max_width=None)
    assert out.shape == (80, 220, 3) and out.dtype == np.uint8
    assert tuple(out[30, 20]) == INLIER and tuple(out[50, 100 + 40]) == INLIER
    assert tuple(out[10, 70]) == OUTLIER and tuple(out[70, 100 + 90]) == OUTLIER
    # The line of the inlier joins its two end points: its middle pixel is green too.
    assert near(out[40, 80], INLIER)
    assert tuple(out[5, 5]) == (GREY, GREY, GREY)


def test_grey_images_give_colour_pictures():
    pts = np.array([[5.0, 5.0]])
    out = draw_matches(np.full((20, 30), GREY, np.uint8), grey(20, 30), pts, pts, max_width=None)
    assert out.shape == (20, 60, 3) and tuple(out[5, 5]) == INLIER
    assert draw_coverage(np.zeros((20, 30), np.uint8), pts).shape == (20, 30, 3)


def test_draw_matches_downscales_the_picture_not_the_geometry():
    left, right = grey(400, 1000), grey(400, 1000)
    pts = np.array([[500.0, 200.0]])
    out = draw_matches(left, right, pts, pts, max_width=1000)
    assert out.shape == (200, 1000, 3)
    # (500, 200) maps to 0.5 * (x + 0.5) - 0.5 = (249.75, 99.75) in each half.
    assert tuple(out[100, 250]) == INLIER and tuple(out[100, 750]) == INLIER


def test_draw_matches_bad_input():
    img = grey(20, 20)
    pts = np.zeros((3, 2))
    with pytest.raises(InputError, match="pts1"):
        draw_matches(img, img, np.zeros((3, 3)), pts)
    with pytest.raises(InputError, match="pts1, pts2"):
        draw_matches(img, img, pts, np.zeros((2, 2)))
    with pytest.raises(InputError, match="inliers"):
        draw_matches(img, img, pts, pts, np.ones(2, dtype=bool))
    with pytest.raises(InputError, match="inliers"):
        draw_matches(img, img, pts, pts, np.ones(3))
    with pytest.raises(InputError, match="image1"):
        draw_matches("left.png", img, pts, pts)
    with pytest.raises(ImageError, match="image2"):
        draw_matches(img, np.full((5, 5), np.nan), pts, pts)
    with pytest.raises(InputError, match="max_lines"):
        draw_matches(img, img, pts, pts, max_lines=-1)


def test_draw_epilines_rectified_lines_are_the_rows_of_the_points():
    left, right = grey(100, 200), grey(100, 200)
    pts1, pts2 = np.array([[50.0, 40.0]]), np.array([[30.0, 40.0]])
    out = draw_epilines(left, right, F_RECTIFIED, pts1, pts2, max_width=None)
    assert out.shape == (100, 400, 3) and out.dtype == np.uint8
    line_color = out[40, 200 + 150]
    assert tuple(line_color) != (GREY, GREY, GREY)
    # The whole row 40 of both images carries the line; row 60 is untouched.
    for x in (5, 120, 190, 205, 290, 395):
        assert tuple(out[40, x]) == tuple(line_color)
    assert np.all(out[60] == GREY)


def test_draw_epilines_only_for_inliers_and_bad_input():
    img = grey(100, 200)
    pts1 = np.array([[50.0, 20.0], [60.0, 70.0]])
    pts2 = pts1 - [10.0, 0.0]
    out = draw_epilines(img, img, F_RECTIFIED, pts1, pts2, np.array([False, True]), max_width=None)
    assert np.all(out[20, 100:140] == GREY) and not np.all(out[70, 100:140] == GREY)
    with pytest.raises(InputError, match="F"):
        draw_epilines(img, img, np.eye(2), pts1, pts2)
    with pytest.raises(InputError, match="F"):
        draw_epilines(img, img, np.full((3, 3), np.nan), pts1, pts2)
    with pytest.raises(InputError, match="num"):
        draw_epilines(img, img, F_RECTIFIED, pts1, pts2, num=0)


def test_clip_line_end_points_lie_on_the_line_and_the_border():
    line = np.array([1.0, -2.0, 30.0]) / np.hypot(1.0, 2.0)
    a, b = clip_line(line, 200, 100)
    for p in (a, b):
        assert abs(line @ [p[0], p[1], 1.0]) < 1e-9
        on_border = np.isclose(p[0], [-0.5, 199.5]).any() or np.isclose(p[1], [-0.5, 99.5]).any()
        assert on_border
    assert clip_line(np.array([0.0, 1.0, -500.0]), 200, 100) is None  # y = 500, below the image
    assert clip_line(np.array([0.0, 0.0, 1.0]), 200, 100) is None  # undefined line


def test_draw_coverage_colours_full_and_empty_cells():
    image = grey(120, 160)
    pts = np.array([[2.0, 2.0], [3.0, 2.0], [2.0, 3.0]])  # all in the top-left cell of a 4 x 3 grid
    out = draw_coverage(image, pts, grid=(4, 3), max_width=None)
    assert out.shape == (120, 160, 3) and out.dtype == np.uint8
    full, empty = out[30, 30].astype(int), out[100, 140].astype(int)  # cell centres, away from text
    assert full[1] > full[2] and empty[2] > empty[1]  # BGR: green cell vs red cell
    outlier_only = draw_coverage(image, pts, np.zeros(3, dtype=bool), grid=(4, 3), max_width=None)
    assert outlier_only[30, 30, 2] > outlier_only[30, 30, 1]  # outliers do not cover anything


def test_draw_coverage_bad_input():
    with pytest.raises(InputError, match="grid"):
        draw_coverage(grey(10, 10), np.zeros((1, 2)), grid=(0, 3))
    with pytest.raises(InputError, match="grid"):
        draw_coverage(grey(10, 10), np.zeros((1, 2)), grid=4)
    with pytest.raises(InputError, match="pts"):
        draw_coverage(grey(10, 10), np.zeros((2,)))


def _threshold_column(picture):
    is_red = np.all(picture == THRESHOLD, axis=2)
    columns = np.flatnonzero(is_red.sum(axis=0) > picture.shape[0] // 2)
    return columns.mean()


def test_residual_histogram_marks_the_threshold():
    residuals = np.concatenate([np.full(50, 0.1), np.full(20, 3.0), [np.inf]])
    one = draw_residual_histogram(residuals, 1.0, max_value=4.0)
    two = draw_residual_histogram(residuals, 2.0, max_value=4.0)
    assert one.shape == (300, 720, 3) and one.dtype == np.uint8
    x1, x2 = _threshold_column(one), _threshold_column(two)
    # Plot area runs from x = 50 to x = 705: threshold 1 of 4 at a quarter, 2 of 4 at half.
    assert abs(x1 - (50 + 655 / 4)) <= 1.5 and abs(x2 - (50 + 655 / 2)) <= 1.5
    # The tallest bar (residual 0.1) is under the threshold: green; the 3 px bar grey.
    assert np.any(np.all(one[:, 70:75] == INLIER, axis=2))  # the bar [0.1, 0.2) px
    assert not np.any(np.all(one[:, 540:560] == INLIER, axis=2))


def test_residual_histogram_bad_input_and_empty():
    with pytest.raises(InputError, match="threshold_px"):
        draw_residual_histogram(np.zeros(3), 0.0)
    with pytest.raises(InputError, match="residuals"):
        draw_residual_histogram(np.zeros((3, 2)), 1.0)
    with pytest.raises(InputError, match="size"):
        draw_residual_histogram(np.zeros(3), 1.0, size=(10, 10))
    out = draw_residual_histogram(np.full(4, np.inf), 1.0, size=(400, 200))
    assert out.shape == (200, 400, 3)


def test_draw_rectified_pair_lines_every_step():
    left, right = grey(100, 80), grey(100, 60)
    out = draw_rectified_pair(left, right, step=20)
    assert out.shape == (100, 140, 3) and out.dtype == np.uint8
    for y in (10, 30, 50, 70, 90):
        assert not np.any(np.all(out[y] == GREY, axis=1))  # the full row, across both images
    for y in (0, 15, 45, 99):
        assert np.all(out[y] == GREY)


def test_draw_rectified_pair_bad_input():
    with pytest.raises(InputError, match="step"):
        draw_rectified_pair(grey(10, 10), grey(10, 10), step=0)
    with pytest.raises(InputError, match="same height"):
        draw_rectified_pair(grey(10, 10), grey(12, 10))


def test_draw_disparity_colours_invalid_black_and_legend():
    disp = np.tile(np.linspace(10.0, 50.0, 64, dtype=np.float32), (32, 1))
    disp[0, 0] = np.nan
    disp[0, 1] = np.inf
    out = draw_disparity(disp, vmin=10.0, vmax=50.0)
    assert out.shape == (32, 64 + 70, 3) and out.dtype == np.uint8
    assert np.all(out[0, 0] == 0) and np.all(out[0, 1] == 0)
    turbo = cv2.applyColorMap(np.array([[0, 255]], dtype=np.uint8), cv2.COLORMAP_TURBO)[0]
    assert np.array_equal(out[5, 0], turbo[0]) and np.array_equal(out[5, 63], turbo[1])
    plain = draw_disparity(disp, vmin=10.0, vmax=50.0, legend=False)
    assert plain.shape == (32, 64, 3) and np.array_equal(plain, out[:, :64])
    # Default range: percentiles of the valid pixels; an all-invalid map is all black.
    assert draw_disparity(disp).shape == (32, 134, 3)
    assert np.all(draw_disparity(np.full((8, 8), np.nan), legend=False) == 0)


def test_draw_disparity_bad_input():
    with pytest.raises(InputError, match="vmin, vmax"):
        draw_disparity(np.zeros((4, 4)), vmin=5.0, vmax=5.0)
    with pytest.raises(InputError, match="disparity"):
        draw_disparity(np.zeros((4, 4, 3)))
    with pytest.raises(InputError, match="disparity"):
        draw_disparity(np.array([["a"]]))
    with pytest.raises(InputError, match="vmin"):
        draw_disparity(np.zeros((4, 4)), vmin=np.nan)


def test_result_figures_and_the_F_they_draw(analyzed):
    result, pair = analyzed
    figures = result_figures(result, pair.image1, pair.image2)
    assert set(figures) == {"matches", "epilines", "coverage", "depth", "residuals"}
    for picture in figures.values():
        assert picture.dtype == np.uint8 and picture.ndim == 3 and picture.shape[1] <= 1600
    F, fit = display_model(result)
    assert fit.kind == "E"  # calibrated, no distortion: the primary model drawn in pixels
    # E's residuals are Sampson distances under this very F.
    m = result.matches
    inl = fit.inliers
    np.testing.assert_allclose(sampson_distance(F, m.pts1[inl], m.pts2[inl]), fit.residuals[inl], atol=1e-6)


def test_display_model_uncalibrated_uses_the_F_fit(rendered_pair):
    result = epipolar.analyze(rendered_pair.image1, rendered_pair.image2)
    F, fit = display_model(result)
    assert fit.kind == "F" and np.array_equal(F, result.F)


def test_depth_evidence_marks_the_points_off_the_plane_and_the_epipole():
    from epipolar.synthetic import make_scene
    from epipolar.viz.depth import EPIPOLE, OFF_PLANE, draw_depth_evidence

    plane = make_scene(seed=5, n_points=200, planar=True)  # its epipole lies inside image 2
    layer = make_scene(seed=5, n_points=20, depth_range=(2.0, 4.0))
    pts1, pts2 = np.vstack([plane.pts1, layer.pts1]), np.vstack([plane.pts2, layer.pts2])
    on = np.r_[np.ones(200, bool), np.zeros(20, bool)]
    image = np.full((plane.image_size[1], plane.image_size[0]), 128, np.uint8)
    out = draw_depth_evidence(image, pts1, pts2, plane.H, on, ~on, plane.F, max_width=None)
    assert out.shape == (*image.shape, 3)
    # Each point keeps its colour at its own pixel (the off-plane ones drawn last, on top).
    for p in pts2[~on]:
        x, y = np.round(p).astype(int)
        assert tuple(out[y, x]) == OFF_PLANE
    drawn_green = [tuple(out[y, x]) == INLIER for x, y in np.round(pts2[on]).astype(int)]
    assert np.mean(drawn_green) > 0.8  # a few lie under an orange line or point
    # The epipole of F in image 2 (F^T e' = 0) gets the cross when inside the picture.
    e = np.linalg.svd(plane.F.T)[2][-1]
    e = e[:2] / e[2]
    x, y = np.round(e).astype(int)
    assert 0 <= x < image.shape[1] and 0 <= y < image.shape[0]
    assert tuple(out[y, x]) == EPIPOLE
    with pytest.raises(InputError, match="off_plane"):
        draw_depth_evidence(image, pts1, pts2, plane.H, on, np.ones(3, bool))


def test_result_figures_show_depth_only_with_a_homography():
    from epipolar.synthetic import make_scene

    scene = make_scene(seed=2, n_points=150, noise_px=0.3)
    blank = np.zeros((scene.image_size[1], scene.image_size[0]), np.uint8)
    result = epipolar.analyze(blank, blank, matches=(scene.pts1, scene.pts2))
    assert "depth" in result_figures(result, blank, blank)
    without_h = epipolar.analyze(blank, blank, matches=(scene.pts1, scene.pts2), fit_homography=False)
    assert "depth" not in result_figures(without_h, blank, blank)
