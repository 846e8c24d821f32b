import json

import cv2
import numpy as np
import pytest

import epipolar
from epipolar import analyze
from epipolar.camera import Camera
from epipolar.errors import CalibrationError, ImageError, InputError, OptionError
from epipolar.geometry import pose_error_deg, rotation_error_deg, translation_error_deg


def test_rendered_multiplane_scene_recovers_the_true_pose(rendered_pair):
    p = rendered_pair
    result = analyze(p.image1, p.image2, p.K)
    assert result.pose is not None
    assert pose_error_deg(result.pose.R, result.pose.t, p.R, p.t) < 1.0
    assert abs(np.linalg.norm(result.pose.t) - 1) < 1e-9
    assert result.verdict == "reliable", result.diagnosis.to_dict()
    assert result.diagnosis.configuration == "calibrated"
    m = result.diagnosis.metrics
    assert m["in_front_share"] > 0.95 and m["median_sampson_px"] < 0.7
    assert set(result.models) == {"F", "E", "H"}
    assert set(result.timings) >= {
        "load",
        "detection",
        "matching",
        "estimation",
        "pose",
        "diagnosis",
        "total",
    }


def test_motorcycle_is_identity_rotation_and_x_translation(motorcycle):
    result = analyze(motorcycle.left, motorcycle.right, motorcycle.camera_left, motorcycle.camera_right)
    assert rotation_error_deg(result.pose.R, np.eye(3)) < 1.0
    assert translation_error_deg(result.pose.t, [-1.0, 0, 0], up_to_sign=False) < 3.0
    assert result.verdict == "reliable"


def test_uncalibrated_pair_gives_f_and_h_but_no_pose(rendered_pair):
    result = analyze(rendered_pair.image1, rendered_pair.image2)
    assert result.pose is None and "E" not in result.models
    assert result.diagnosis.configuration == "uncalibrated"
    skipped = {r.check for r in result.diagnosis.reasons if r.passed is None}
    assert {"cheirality", "parallax"} <= skipped


def test_identical_images_are_degenerate_not_an_error(rendered_pair):
    result = analyze(rendered_pair.image1, rendered_pair.image1.copy(), rendered_pair.K)
    assert result.verdict == "unreliable"
    assert result.diagnosis.configuration == "degenerate"
    assert any(r.check == "motion" and r.passed is False for r in result.diagnosis.reasons)


def test_planar_scene_is_labelled_planar():
    from render import render_pair

    p = render_pair(planar=True, rotation_deg=6.0, baseline=1.0)
    result = analyze(p.image1, p.image2)
    assert result.diagnosis.configuration == "planar_or_panoramic"
    assert result.verdict == "unreliable"


def test_unrelated_images_have_too_few_matches_or_inliers():
    rng = np.random.default_rng(0)
    a = rng.integers(0, 255, (300, 400), dtype=np.uint8)
    b = rng.integers(0, 255, (300, 400), dtype=np.uint8)
    result = analyze(a, b)
    assert result.verdict == "unreliable"


def test_blank_images_are_insufficient():
    blank = np.full((240, 320), 100, np.uint8)
    result = analyze(blank, blank, np.array([[300.0, 0, 160], [0, 300, 120], [0, 0, 1]]))
    assert result.verdict == "unreliable" and result.diagnosis.configuration == "insufficient"
    assert result.models["E"].ok is False and result.pose is None
    json.dumps(result.to_dict(), allow_nan=False)


def test_user_matches_skip_detection(rendered_pair):
    first = analyze(rendered_pair.image1, rendered_pair.image2, rendered_pair.K, max_image_side=320)
    again = analyze(rendered_pair.image1, rendered_pair.image2, rendered_pair.K, matches=first.matches)
    assert "detection" not in again.timings
    # The Matches record carries the working scale, so the thresholds and the inliers are the same.
    assert np.array_equal(again.models["E"].inliers, first.models["E"].inliers)
    raw = analyze(
        rendered_pair.image1,
        rendered_pair.image2,
        rendered_pair.K,
        matches=(first.matches.pts1, first.matches.pts2),
    )
    assert raw.matches.matcher == "user" and "detection" not in raw.timings


def test_threshold_is_in_pixels_of_the_working_image(rendered_pair):
    """The guide's rule: resize for speed, scale the thresholds with it (docs/conventions.md)."""
    side = max(rendered_pair.image1.shape[:2])
    small = analyze(rendered_pair.image1, rendered_pair.image2, rendered_pair.K, max_image_side=side // 2)
    full = analyze(rendered_pair.image1, rendered_pair.image2, rendered_pair.K, max_image_side=None)
    assert full.matches.working_scale == 1.0
    assert small.matches.working_scale == pytest.approx(0.5, abs=0.01)
    for kind in ("F", "E"):
        assert full.models[kind].threshold_px == pytest.approx(1.0)
        assert small.models[kind].threshold_px == pytest.approx(1.0 / small.matches.working_scale)
    raw = analyze(
        rendered_pair.image1,
        rendered_pair.image2,
        rendered_pair.K,
        matches=(small.matches.pts1, small.matches.pts2),
    )
    assert raw.models["F"].threshold_px == pytest.approx(1.0)  # your own matches: their own pixels


def test_same_input_same_output(rendered_pair):
    a = analyze(rendered_pair.image1, rendered_pair.image2, rendered_pair.K).to_dict(include_matrices=True)
    b = analyze(rendered_pair.image1, rendered_pair.image2, rendered_pair.K).to_dict(include_matrices=True)
    a.pop("timings"), b.pop("timings")
    for d in (a, b):
        for model in d["models"].values():
            model.pop("seconds")
    assert json.dumps(a, sort_keys=True) == json.dumps(b, sort_keys=True)


def test_to_dict_is_json_and_logs_metrics_not_matrices(rendered_pair):
    result = analyze(rendered_pair.image1, rendered_pair.image2, rendered_pair.K)
    d = result.to_dict()
    text = json.dumps(d, allow_nan=False)
    assert "matrix" not in d["models"]["F"] and "R" not in d["pose"]
    assert d["verdict"] == result.verdict and d["diagnosis"]["metrics"]["num_matches"] == len(result.matches)
    full = result.to_dict(include_matrices=True)
    assert np.allclose(full["pose"]["R"], result.pose.R)
    assert len(text) < 20000


def test_max_image_side_keeps_points_in_input_pixels(rendered_pair):
    result = analyze(rendered_pair.image1, rendered_pair.image2, rendered_pair.K, max_image_side=400)
    assert result.matches.pts1[:, 0].max() > 400
    assert pose_error_deg(result.pose.R, result.pose.t, rendered_pair.R, rendered_pair.t) < 2.0


def test_paths_and_camera_objects(tmp_path, rendered_pair):
    p1, p2 = tmp_path / "a.png", tmp_path / "b.png"
    cv2.imwrite(str(p1), rendered_pair.image1)
    cv2.imwrite(str(p2), rendered_pair.image2)
    camera = Camera(rendered_pair.K, image_size=(800, 600))
    result = analyze(p1, p2, camera)
    assert result.inputs["image1"] == str(p1) and result.verdict == "reliable"


def test_bad_input_raises_one_line_errors(tmp_path, rendered_pair):
    K = rendered_pair.K
    with pytest.raises(ImageError, match="missing.png"):
        analyze(tmp_path / "missing.png", rendered_pair.image2, K)
    with pytest.raises(CalibrationError, match="camera1"):
        analyze(rendered_pair.image1, rendered_pair.image2, Camera(K, image_size=(640, 480)))
    small = cv2.resize(rendered_pair.image2, (400, 300))
    with pytest.raises(CalibrationError, match="one camera"):
        analyze(rendered_pair.image1, small, K)
    bad_K = K.copy()
    bad_K[0, 0] = np.nan
    with pytest.raises(InputError, match="finite"):
        analyze(rendered_pair.image1, rendered_pair.image2, bad_K)
    with pytest.raises(OptionError, match="did you mean threshold_px"):
        analyze(rendered_pair.image1, rendered_pair.image2, K, threshold=2.0)
    with pytest.raises(OptionError, match="features"):
        analyze(rendered_pair.image1, rendered_pair.image2, K, features="surf")
    with pytest.raises(InputError, match="camera1"):
        analyze(rendered_pair.image1, rendered_pair.image2, None, K)
    for error in (ImageError, CalibrationError, OptionError):
        assert issubclass(error, epipolar.EpipolarError) and issubclass(error, ValueError)


def test_one_pixel_thin_images_are_insufficient_not_a_crash():
    thin = np.random.default_rng(0).integers(0, 255, (1, 3000), dtype=np.uint8)
    result = analyze(thin, thin, max_image_side=1000)
    assert result.verdict == "unreliable" and result.diagnosis.configuration == "insufficient"


def test_downscaling_maps_each_axis_with_its_own_factor():
    # 3072x2048 at 1024 px is 1024x683: sy = 683/2048, not 1/3. A blob at a known spot must come back
    # at that spot in input pixels (within the blob detector's own precision).
    from epipolar.twoview import working_gray

    image = np.zeros((2048, 3072), np.uint8)
    cv2.circle(image, (1536, 2000), 12, 255, -1)
    gray, (sx, sy) = working_gray(image, 1024)
    assert gray.shape == (683, 1024) and sy == 683 / 2048 and sx == 1024 / 3072
    moments = cv2.moments(gray)
    y_back = (moments["m01"] / moments["m00"] + 0.5) / sy - 0.5
    assert abs(y_back - 2000) < 0.3


def test_repeated_matches_are_evidence_once(rendered_pair):
    rng = np.random.default_rng(0)
    p1 = np.repeat(rng.uniform(0, 640, (12, 2)), 5, axis=0)
    p2 = np.repeat(rng.uniform(0, 480, (12, 2)), 5, axis=0)
    blank = np.zeros((480, 640), np.uint8)
    result = analyze(blank, blank, rendered_pair.K, matches=(p1, p2))
    m = result.diagnosis.metrics
    assert m["num_matches"] == 12 and m["num_duplicate_matches"] == 48
    assert result.verdict == "unreliable"
