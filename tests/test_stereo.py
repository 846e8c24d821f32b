"""Dense stereo on rendered rectified pairs with exact disparity, 3D, and the file formats."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from epipolar.bench.stereo import disparity_metrics
from epipolar.errors import ImageError, InputError, OptionError
from epipolar.io.middlebury import read_middlebury_calib
from epipolar.io.pfm import read_pfm, write_pfm
from epipolar.io.ply import read_ply, write_ply
from epipolar.stereo import DisparityOptions, compute_disparity, fill_holes, match_pair
from epipolar.stereo.disparity import range_from_matches
from epipolar.stereo.reconstruct import (
    RectifiedGeometry,
    depth_from_disparity,
    depth_to_png16,
    points_from_disparity,
)
from epipolar.viz import draw_disparity, draw_rectified_pair

SIZE = (480, 360)  # (W, H)


def _texture(seed: int, width: int, height: int) -> np.ndarray:
    """Band-limited random texture, float32 (H, W) in [0, 255], smooth enough for bilinear sampling."""
    rng = np.random.default_rng(seed)
    coarse = rng.uniform(0, 255, (height // 2 + 8, width // 2 + 8)).astype(np.float32)
    fine = cv2.resize(coarse, None, fx=2, fy=2, interpolation=cv2.INTER_CUBIC)
    return cv2.GaussianBlur(fine, (0, 0), 0.8)


def render_rectified(disparity_of, seed: int = 0, size=SIZE, seen_from_right=None):
    """A rectified pair of a scene whose left-view disparity is ``disparity_of(x, y)`` (px).

    The left image samples the texture at (x, y); the right image at the left pixel it sees, found by
    solving ``x_right = x_left - d(x_left, y)`` with fixed-point steps (exact for smooth surfaces), or
    given by ``seen_from_right(x_right, y)`` for scenes with occlusions.
    Returns (left BGR, right BGR, gt disparity (H, W) float32).
    """
    width, height = size
    tex = _texture(seed, width + 400, height)
    xs, ys = np.meshgrid(np.arange(width, dtype=np.float32), np.arange(height, dtype=np.float32))
    offset = 300.0  # texture column of left x = 0, so right images can look left of it
    left = cv2.remap(tex, xs + offset, ys, cv2.INTER_LINEAR)
    # For the right image find, per right pixel, the left x with x - d(x) = x_right (fixed point).
    x_left = xs.copy()
    for _ in range(30):
        x_left = xs + disparity_of(x_left, ys)
    if seen_from_right is not None:
        x_left = seen_from_right(xs, ys)
    right = cv2.remap(tex, x_left + offset, ys, cv2.INTER_LINEAR)
    gt = disparity_of(xs, ys).astype(np.float32)
    to_bgr = lambda a: cv2.cvtColor(np.clip(a, 0, 255).astype(np.uint8), cv2.COLOR_GRAY2BGR)  # noqa: E731
    return to_bgr(left), to_bgr(right), gt


def test_fronto_parallel_plane_is_exact():
    left, right, gt = render_rectified(lambda x, y: np.full_like(x, 23.0))
    result = compute_disparity(left, right)
    metrics = disparity_metrics(result.disparity, gt)
    assert result.range_source == "sparse"
    assert result.min_disparity <= 23 < result.min_disparity + result.num_disparities
    assert metrics["bad"] < 1.0
    assert metrics["density"] == 100.0
    # Padding: the leftmost columns see the plane too (x >= d) and get the right value there.
    strip = result.disparity[:, 30:60]
    assert np.nanmedian(np.abs(strip - 23.0)) < 0.25


def test_slanted_plane_within_half_pixel():
    left, right, gt = render_rectified(lambda x, y: 12.0 + 0.05 * x + 0.02 * y, seed=1)
    result = compute_disparity(left, right)
    error = np.abs(result.disparity - gt)
    assert np.median(error[:, 60:]) < 0.3
    assert disparity_metrics(result.disparity, gt)["bad"] < 5.0


def _in_box(x, y):
    return (x > 200) & (x < 330) & (y > 100) & (y < 260)


def _step_scene(x, y):
    """Background at 16 px, a nearer box at 40 px: occlusions on the box's left side in the right view."""
    return np.where(_in_box(x, y), 40.0, 16.0).astype(np.float32)


def _step_seen_from_right(x_right, y):
    """The box occludes the background: a right pixel sees the box when x_right + 40 falls on it."""
    return np.where(_in_box(x_right + 40, y), x_right + 40, x_right + 16).astype(np.float32)


def test_holes_are_filled_with_background():
    left, right, gt = render_rectified(_step_scene, seed=2, seen_from_right=_step_seen_from_right)
    raw = compute_disparity(left, right, fill_holes=False)
    filled = compute_disparity(left, right)
    assert raw.density < 1.0  # the occluded strip beside the box has no measured value
    assert filled.density == 1.0
    bad_raw = disparity_metrics(raw.disparity, gt)["bad"]
    bad_filled = disparity_metrics(filled.disparity, gt)["bad"]
    assert bad_filled < bad_raw / 2
    assert bad_filled < 3.0
    # Filled pixels have no confidence; measured ones do.
    assert np.all(filled.confidence[~filled.measured] == 0)
    assert np.median(filled.confidence[filled.measured]) > 0.5


def test_given_range_and_bm():
    left, right, gt = render_rectified(lambda x, y: np.full_like(x, 30.0), seed=3)
    result = compute_disparity(left, right, method="bm", block_size=9, min_disparity=16, num_disparities=32)
    assert (result.min_disparity, result.num_disparities, result.range_source) == (16, 32, "given")
    assert disparity_metrics(result.disparity, gt)["bad"] < 5.0


def test_range_misses_disparities_beyond_it():
    """A range that stops below the scene's disparity cannot find it: the reason the range matters."""
    left, right, gt = render_rectified(lambda x, y: np.full_like(x, 60.0), seed=4)
    narrow = compute_disparity(left, right, min_disparity=0, num_disparities=32)
    assert disparity_metrics(narrow.disparity, gt)["bad"] > 90


def test_range_from_matches_falls_back_without_matches():
    flat = np.full((120, 160, 3), 128, np.uint8)
    result = compute_disparity(flat, flat)
    assert result.range_source == "default"
    matches = match_pair(flat, flat)
    assert range_from_matches(matches)[0] is None


def test_wls_option_gives_a_map():
    left, right, gt = render_rectified(lambda x, y: np.full_like(x, 20.0), seed=5)
    result = compute_disparity(left, right, wls=True)
    assert "wls_s" in result.timings
    assert disparity_metrics(result.disparity, gt)["bad"] < 10.0


def test_options_are_checked():
    with pytest.raises(OptionError, match="num_disparities"):
        DisparityOptions(num_disparities=40)
    with pytest.raises(OptionError, match="block_size"):
        DisparityOptions(block_size=4)
    with pytest.raises(TypeError):
        DisparityOptions(blocksize=5)
    with pytest.raises(OptionError, match="blocksize: unknown"):
        compute_disparity(np.zeros((10, 20), np.uint8), np.zeros((10, 20), np.uint8), blocksize=5)
    with pytest.raises(InputError, match="right"):
        compute_disparity(np.zeros((10, 20), np.uint8), np.zeros((10, 21), np.uint8))


def test_fill_holes_takes_the_smaller_neighbour():
    d = np.array([[10, np.nan, np.nan, 30], [np.nan, 5, np.nan, np.nan], [np.nan] * 4], np.float32)
    filled = fill_holes(d)
    np.testing.assert_array_equal(filled[0], [10, 10, 10, 30])
    np.testing.assert_array_equal(filled[1], [5, 5, 5, 5])
    assert np.isnan(filled[2]).all()


def test_depth_closed_form_matches_reproject_image_to_3d():
    geometry = RectifiedGeometry(focal=700.0, cx=320.0, cy=240.0, baseline=0.12, doffs=3.0, unit="m")
    rng = np.random.default_rng(0)
    disparity = rng.uniform(5, 80, (48, 64)).astype(np.float32)
    disparity[3, 4] = np.nan
    disparity[5, 6] = -10.0  # d + doffs < 0: behind infinity
    depth = depth_from_disparity(disparity, geometry)
    assert np.isnan(depth[3, 4]) and np.isnan(depth[5, 6])
    assert depth[0, 0] == pytest.approx(700 * 0.12 / (disparity[0, 0] + 3.0), rel=1e-5)
    closed, _ = points_from_disparity(disparity, geometry)
    via_q, _ = points_from_disparity(disparity, geometry, use_q=True)
    np.testing.assert_allclose(closed, via_q, rtol=1e-4, atol=1e-5)
    back = RectifiedGeometry.from_q(geometry.q(), unit="m")
    assert (back.focal, back.cx, back.cy) == (700.0, 320.0, 240.0)
    assert back.baseline == pytest.approx(0.12) and back.doffs == pytest.approx(3.0)


def test_depth_range_mask_and_png16():
    geometry = RectifiedGeometry(focal=100.0, cx=1.0, cy=1.0, baseline=1.0, unit="m")
    disparity = np.array([[10.0, 50.0, 100.0]], np.float32)  # depths 10, 2, 1 m
    depth = depth_from_disparity(disparity, geometry, z_range=(1.5, 5.0))
    assert np.isnan(depth[0, 0]) and depth[0, 1] == pytest.approx(2.0) and np.isnan(depth[0, 2])
    png = depth_to_png16(depth_from_disparity(disparity, geometry), "m")
    assert png.dtype == np.uint16
    np.testing.assert_array_equal(png, [[10000, 2000, 1000]])


def test_pfm_round_trip_and_orientation(tmp_path):
    image = np.arange(12, dtype=np.float32).reshape(3, 4)
    image[1, 2] = np.inf
    write_pfm(tmp_path / "a.pfm", image)
    back = read_pfm(tmp_path / "a.pfm")
    np.testing.assert_array_equal(back, image)
    # Rows are stored bottom to top: the first stored row is the last image row.
    raw = (tmp_path / "a.pfm").read_bytes()
    first = np.frombuffer(raw[len(b"Pf\n4 3\n-1.0\n") :][:16], "<f4")
    np.testing.assert_array_equal(first, image[2])
    colour = np.random.default_rng(0).random((2, 3, 3)).astype(np.float32)
    write_pfm(tmp_path / "c.pfm", colour)
    np.testing.assert_array_equal(read_pfm(tmp_path / "c.pfm"), colour)
    (tmp_path / "bad.pfm").write_bytes(b"P6\n1 1\n255\n\x00\x00\x00")
    with pytest.raises(ImageError, match="not a PFM"):
        read_pfm(tmp_path / "bad.pfm")
    (tmp_path / "short.pfm").write_bytes(b"Pf\n4 3\n-1.0\n" + b"\x00" * 10)
    with pytest.raises(ImageError, match="truncated"):
        read_pfm(tmp_path / "short.pfm")


def test_ply_round_trip(tmp_path):
    rng = np.random.default_rng(1)
    points = rng.normal(size=(50, 3)).astype(np.float32)
    colors = rng.integers(0, 256, (50, 3)).astype(np.uint8)
    write_ply(tmp_path / "p.ply", points, colors)
    text = (tmp_path / "p.ply").read_bytes()
    assert text.startswith(b"ply\nformat binary_little_endian 1.0\nelement vertex 50\n")
    assert len(text) - text.index(b"end_header\n") - len(b"end_header\n") == 50 * 15
    back_points, back_colors = read_ply(tmp_path / "p.ply")
    np.testing.assert_array_equal(back_points, points)
    np.testing.assert_array_equal(back_colors, colors)
    write_ply(tmp_path / "q.ply", points)
    assert read_ply(tmp_path / "q.ply")[1] is None


def test_middlebury_calib(tmp_path):
    path = tmp_path / "calib.txt"
    path.write_text(
        "cam0=[999.421 0 294.182; 0 999.421 252.932; 0 0 1]\n"
        "cam1=[999.421 0 326.96; 0 999.421 252.932; 0 0 1]\n"
        "doffs=32.778\nbaseline=193.001\nwidth=741\nheight=497\nndisp=70\nvmin=7\nvmax=65\n"
    )
    calib = read_middlebury_calib(path)
    assert calib.focal == pytest.approx(999.421) and calib.baseline == pytest.approx(193.001)
    assert calib.doffs == pytest.approx(calib.camera1.K[0, 2] - calib.camera0.K[0, 2], abs=1e-6)
    assert calib.camera0.image_size == (741, 497) and calib.ndisp == 70
    path.write_text("cam0=[1 0 0; 0 1 0]\n")
    with pytest.raises(InputError, match="cam0"):
        read_middlebury_calib(path)


def test_pictures():
    left = np.zeros((50, 60), np.uint8)
    right = np.zeros((50, 60, 3), np.uint8)
    pair = draw_rectified_pair(left, right, step=10)
    assert pair.shape == (50, 120, 3) and pair.dtype == np.uint8
    assert pair[5].any() and not pair[6].any()  # lines at 5, 15, 25, ...
    disparity = np.linspace(0, 50, 60 * 40, dtype=np.float32).reshape(40, 60)
    disparity[0, 0] = np.nan
    image = draw_disparity(disparity)
    assert image.shape[0] == 40 and image.shape[1] > 60 and image.dtype == np.uint8
    assert not image[0, 0].any()
    plain = draw_disparity(disparity, vmin=0, vmax=50, legend=False)
    assert plain.shape == (40, 60, 3)
    assert not np.array_equal(plain[20, 5], plain[20, 55])


def test_real_pairs_beat_half_of_the_guide(shared_data):
    from epipolar.bench.stereo import aloe_full, motorcycle_quarter

    for pair, guide_bad in ((motorcycle_quarter(shared_data), 26.4), (aloe_full(shared_data), 25.0)):
        result = compute_disparity(pair.left, pair.right)
        assert disparity_metrics(result.disparity, pair.gt)["bad"] < guide_bad / 2, pair.name


def test_motorcycle_depth_error(shared_data):
    from epipolar.bench.stereo import motorcycle_quarter, relative_depth_error

    pair = motorcycle_quarter(shared_data)
    relative = relative_depth_error(pair, compute_disparity(pair.left, pair.right).disparity)
    assert np.nanmedian(relative) < 0.05
    assert np.isfinite(relative).mean() > 0.99
