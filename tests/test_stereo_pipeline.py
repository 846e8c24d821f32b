"""The stereo pipelines as library functions: ``epipolar.stereo.pipeline`` against ground truth."""

from __future__ import annotations

import numpy as np
import pytest

from epipolar.camera import Camera
from epipolar.errors import CalibrationError, InputError, OptionError
from epipolar.stereo.disparity import DisparityOptions
from epipolar.stereo.pipeline import (
    depth_from_rectified,
    depth_from_rig,
    geometry_of_pair,
    rectify_from_fundamental,
    rectify_with_rig,
)
from epipolar.stereo.rectify import RectificationError
from epipolar.stereo.rig import StereoRig

K = np.array([[500.0, 0, 239.5], [0, 500.0, 179.5], [0, 0, 1]])
BASELINE = 0.1


@pytest.fixture(scope="module")
def pair():
    from test_stereo import render_rectified

    return render_rectified(lambda x, y: 20.0 + 0.02 * x, seed=11)


@pytest.fixture(scope="module")
def rig():
    cam = Camera(K, image_size=(480, 360))
    return StereoRig(cam, cam, np.eye(3), [-BASELINE, 0, 0])


def test_depth_of_a_rectified_pair_matches_the_truth(pair):
    left, right, gt = pair
    geometry = geometry_of_pair((480, 360), 500.0, BASELINE)
    assert (geometry.cx, geometry.cy) == (239.5, 179.5)
    result = depth_from_rectified(left, right, geometry)
    assert result.check.ok
    assert np.median(np.abs(result.disparity.disparity - gt)[:, 40:]) < 0.3
    truth = 500.0 * BASELINE / gt
    assert np.nanmedian(np.abs(result.depth - truth) / truth) < 0.02
    summary = result.to_dict()
    assert summary["points"] == len(result.points) == np.isfinite(result.depth).sum()
    assert summary["depth"]["unit"] == "m" and summary["geometry"]["focal_px"] == 500.0
    assert list(summary)[0] == "rectification_check" and list(summary)[-1] == "timings"


def test_depth_range_drops_points(pair):
    left, right, gt = pair
    geometry = geometry_of_pair((480, 360), 500.0, BASELINE)
    full = depth_from_rectified(left, right, geometry)
    near = depth_from_rectified(left, right, geometry, z_range=(0.0, float(np.median(full.points[:, 2]))))
    assert 0.3 * len(full.points) < len(near.points) < 0.7 * len(full.points)
    assert near.points[:, 2].max() <= np.median(full.points[:, 2])
    with pytest.raises(InputError, match="^z_range: "):
        depth_from_rectified(left, right, geometry, z_range=(2.0, 1.0))


def test_depth_without_calibration_is_disparity_only(pair):
    left, right, _ = pair
    result = depth_from_rectified(left, right)
    assert result.depth is None and "depth" not in result.to_dict()
    valid = np.isfinite(result.disparity.disparity)
    np.testing.assert_array_equal(result.points[:, 2], result.disparity.disparity[valid])


def test_depth_from_rig_equals_the_rectified_truth(pair, rig):
    left, right, gt = pair
    result = depth_from_rig(left, right, rig)
    assert result.check.ok and "rectify_s" in result.timings
    assert result.geometry.baseline == pytest.approx(BASELINE)
    assert np.nanmedian(result.depth) == pytest.approx(np.median(500 * BASELINE / gt), rel=0.02)


def test_pipeline_errors_name_the_argument(pair, rig):
    left, right, _ = pair
    with pytest.raises(CalibrationError, match="^rig: calibrated for 480x360 images, these are 240x180"):
        depth_from_rig(left[::2, ::2], right[::2, ::2], rig)
    with pytest.raises(InputError, match="^rig: expected a StereoRig"):
        rectify_with_rig(left, right, "rig.yaml")
    with pytest.raises(InputError, match="^options: "):
        depth_from_rectified(left, right, options={"method": "bm"})
    with pytest.raises(OptionError, match="^num_disparities: "):
        DisparityOptions(num_disparities=40)
    with pytest.raises(RectificationError, match="does not look rectified"):
        depth_from_rectified(left, np.roll(right, 7, axis=0))
    with pytest.raises(RectificationError, match="no disparity"):
        depth_from_rectified(left, left)
    for message in ("--", "pass --rig"):
        try:
            depth_from_rectified(left, np.roll(right, 7, axis=0))
        except RectificationError as exc:
            assert message not in str(exc)


def test_rectify_with_rig_is_a_verdict(pair, rig):
    left, right, _ = pair
    good = rectify_with_rig(left, right, rig)
    assert good.ok and good.check["median_abs_dy_px"] < 0.5
    assert list(good.to_dict()) == ["mode", "check", "ok", "reasons"]
    tilted = StereoRig(rig.camera1, rig.camera2, _rotation_x(3.0), [-BASELINE, 0, 0])
    bad = rectify_with_rig(left, right, tilted)
    assert not bad.ok and bad.to_dict()["ok"] is False and "wrong rig" in bad.reasons[0]


def _rotation_x(degrees: float) -> np.ndarray:
    a = np.radians(degrees)
    return np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])


def test_rectify_from_fundamental_puts_matches_on_rows(rendered_pair):
    result = rectify_from_fundamental(rendered_pair.image1, rendered_pair.image2)
    assert result.mode == "uncalibrated" and result.inliers >= 8
    assert result.check["median_abs_dy_px"] < 0.5
    summary = result.to_dict()
    assert np.asarray(summary["H1"]).shape == (3, 3) and summary["ok"] == (not result.reasons)


def test_rectify_from_fundamental_refuses_identical_images(pair):
    left, _, _ = pair
    with pytest.raises(RectificationError, match="no epipolar geometry"):
        rectify_from_fundamental(left, left)
