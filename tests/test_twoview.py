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
    kwargs = {"escalate": False}  # one attempt at each working side
    small = analyze(
        rendered_pair.image1, rendered_pair.image2, rendered_pair.K, max_image_side=side // 2, **kwargs
    )
    full = analyze(rendered_pair.image1, rendered_pair.image2, rendered_pair.K, max_image_side=None, **kwargs)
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
        d["diagnosis"]["attempts"] = _without_seconds(d["diagnosis"]["attempts"])  # when it escalated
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


# ------------------------------------------------------------------------------------------------
# The resolution policy (issue 12): start coarse, escalate when the evidence is thin


def _without_seconds(attempts):
    return [{k: v for k, v in a.items() if k not in ("seconds", "timings")} for a in attempts]


def test_thin_evidence_escalates_records_every_attempt_and_keeps_the_best_supported(rendered_pair):
    p = rendered_pair
    # A 128 px copy with 60 features: too few inliers for the image, so analyze looks again finer.
    result = analyze(p.image1, p.image2, p.K, max_image_side=128, max_features=60)
    attempts = result.diagnosis.attempts
    assert len(attempts) >= 2
    sides = [max(a["working_size"]) for a in attempts]
    assert sides == sorted(sides) and sides[0] == 128 and sides[1] == 256
    assert [a["changes"]["max_features"] for a in attempts[:2]] == [60, 120]
    assert attempts[0]["escalate_because"], attempts[0]
    assert sum(a["chosen"] for a in attempts) == 1
    chosen = next(a for a in attempts if a["chosen"])
    best = max(attempts, key=lambda a: a["num_inliers"])
    caution = {"unreliable": 0, "weak": 1, "reliable": 2}
    if len({a["verdict"] for a in attempts}) > 1 and best["escalate_because"]:
        # Resolution did not settle it: the most cautious attempt stands.
        assert caution[chosen["verdict"]] == min(caution[a["verdict"]] for a in attempts)
    else:
        assert chosen["num_inliers"] == best["num_inliers"]
    assert result.diagnosis.metrics["num_inliers"] == chosen["num_inliers"]
    assert result.verdict == chosen["verdict"]
    finest = attempts[-1]
    assert finest["num_inliers"] > attempts[0]["num_inliers"]
    if result.verdict == "reliable":
        assert pose_error_deg(result.pose.R, result.pose.t, p.R, p.t) < 2.0
    # Deterministic: the same pair and options give the same attempts.
    again = analyze(p.image1, p.image2, p.K, max_image_side=128, max_features=60)
    assert _without_seconds(again.diagnosis.attempts) == _without_seconds(attempts)
    assert json.loads(json.dumps(result.to_dict(), allow_nan=False))["diagnosis"]["attempts"]
    # One load for all attempts, counted once in the total; every attempt's work in it too.
    assert result.timings["load"] > 0
    assert result.timings["total"] >= sum(a["seconds"] for a in attempts)
    _assert_attempts_printed(result)
    # The report lists the same lines, the kept one marked.
    from html import unescape

    from epipolar.report import build_report
    from epipolar.wording import attempt_lines, longest_side

    page = unescape(build_report(result, p.image1, p.image2))
    for a, line in zip(attempts, attempt_lines(attempts, longest_side(result.inputs)), strict=True):
        assert (f'<li class="chosen">{line}</li>' in page) == a["chosen"] and line in page


def _assert_attempts_printed(result):
    """The terminal summary lists every attempt with flags a user can pass, its support, why the
    evidence was thin, and marks the one attempt the printed verdict comes from."""
    from rich.console import Console

    from epipolar.terminal import render

    console = Console(width=400, record=True)
    console.print(render(result))
    lines = [line for line in console.export_text().splitlines() if line.startswith("attempt ")]
    attempts = result.diagnosis.attempts
    assert len(lines) == len(attempts)
    assert sum("<- the result" in line for line in lines) == 1
    longest = max(max(result.inputs["size1"]), max(result.inputs["size2"]))
    for line, a in zip(lines, attempts, strict=True):
        assert "None" not in line, line  # no flag value spells "full resolution"
        side = a["changes"]["max_image_side"]
        assert f"--max-image-side {longest if side is None else side}," in line
        assert (
            f"{a['verdict']}, {a['configuration']}, {a['num_inliers']} inliers of {a['num_matches']}" in line
        )
        assert ("<- the result" in line) == a["chosen"]
        assert ("evidence thin: " in line) == bool(a["escalate_because"])
        assert all(why in line for why in a["escalate_because"])


def _same_as_with_every_check(monkeypatch, *args, **kwargs):
    """analyze(*args, **kwargs) against the same with every attempt's whole diagnosis (no
    deferred second-motion search): the same result and attempts, but that a first attempt which
    left its search out (``not_run``) may lack that check's failure. Returns the result."""
    import epipolar.twoview as twoview

    result = analyze(*args, **kwargs)
    attempts = result.diagnosis.attempts
    chosen = next(a for a in attempts if a["chosen"])
    for a in attempts:
        if "not_run" in a:  # only a first attempt that can neither be returned nor decide the verdict
            assert a is attempts[0] and not a["chosen"] and a["not_run"] == ["second_motion"]
            assert chosen["num_inliers"] > a["num_inliers"] and not chosen["escalate_because"]
    assert result.diagnosis.deferred == ()
    whole = twoview._analyze_loaded
    with monkeypatch.context() as patch:
        patch.setattr(twoview, "_analyze_loaded", lambda *a: whole(*a[:6], False))
        reference = analyze(*args, **kwargs)
    ours, theirs = result.to_dict(), reference.to_dict()
    for a, b in zip(ours["diagnosis"]["attempts"], theirs["diagnosis"]["attempts"], strict=True):
        if a.pop("not_run", None):
            assert set(b["failed"]) - set(a["failed"]) <= {"second_motion"}
            assert a["verdict"] == b["verdict"] or "second_motion" in b["failed"]
            a["verdict"], a["failed"] = b["verdict"], b["failed"]
    for d in (ours, theirs):
        d.pop("timings")
        d["models"] = {k: {f: v for f, v in m.items() if f != "seconds"} for k, m in d["models"].items()}
        d["diagnosis"]["attempts"] = _without_seconds(d["diagnosis"]["attempts"])
    assert ours == theirs
    return result


def test_a_first_attempt_that_can_decide_runs_its_deferred_search(rendered_pair, monkeypatch):
    p = rendered_pair
    # Both attempts near a bound here: the first one's verdict can decide, so it is complete.
    result = _same_as_with_every_check(
        monkeypatch, p.image1, p.image2, p.K, max_image_side=128, max_features=60
    )
    attempts = result.diagnosis.attempts
    assert len(attempts) == 2 and attempts[1]["escalate_because"] and "not_run" not in attempts[0]


def test_a_superseded_first_attempt_leaves_out_only_its_second_motion_search(shared_data, monkeypatch):
    from epipolar.bench.datasets import strecha_images

    a, b = strecha_images(shared_data / "pose" / "strecha_fountain-P11")[:2]
    # The first attempt's pose uncertainty is near its bound; the 1024 px look is clear of every bound.
    from rich.console import Console

    from epipolar.terminal import render

    result = _same_as_with_every_check(monkeypatch, a.path, b.path, a.camera, b.camera)
    attempts = result.diagnosis.attempts
    assert len(attempts) == 2 and attempts[0]["not_run"] == ["second_motion"]
    console = Console(record=True, width=200)
    console.print(render(result))
    assert "(second_motion not run)" in console.export_text()


def test_escalate_false_keeps_the_first_attempt(rendered_pair):
    p = rendered_pair
    once = analyze(p.image1, p.image2, p.K, max_image_side=128, max_features=60, escalate=False)
    assert once.diagnosis.attempts == ()
    assert max(once.inputs["working_size"]) <= 160


def test_clear_evidence_does_not_escalate():
    from render import render_pair

    # The default rendered pair (baseline 0.6) has a translation sd of 0.33-0.35 deg at 512 px, three
    # of them its 1 deg bound: not clear evidence. A baseline of 1.0 gives 0.23 deg.
    p = render_pair(baseline=1.0)
    result = analyze(p.image1, p.image2, p.K)
    assert result.verdict == "reliable" and result.diagnosis.attempts == ()
    assert 3 * result.diagnosis.metrics["translation_std_deg"] < 0.8


def test_wide_frames_keep_a_usable_short_side():
    from epipolar.twoview import working_gray

    frame = np.zeros((376, 1241), dtype=np.uint8)
    gray, (sx, sy) = working_gray(frame, 512)
    assert gray.shape[0] * gray.shape[1] >= 512 * 512 / 1.5 * 0.99 and gray.shape[0] >= 220
    assert abs(sx - gray.shape[1] / 1241) < 1e-12 and abs(sy - gray.shape[0] / 376) < 1e-12
    photo, _ = working_gray(np.zeros((2048, 3072), dtype=np.uint8), 512)
    assert photo.shape == (341, 512)


def test_escalation_options_are_validated():
    with pytest.raises(OptionError, match="^escalate:"):
        analyze(np.zeros((64, 64), np.uint8), np.zeros((64, 64), np.uint8), escalate="yes")


def test_user_matches_in_any_order_give_the_same_verdict_and_pose(rendered_pair):
    p = rendered_pair
    found = analyze(p.image1, p.image2, p.K).matches
    order = np.random.default_rng(3).permutation(len(found))
    a = analyze(p.image1, p.image2, p.K, matches=(found.pts1, found.pts2))
    b = analyze(p.image1, p.image2, p.K, matches=(found.pts1[order], found.pts2[order]))
    assert a.verdict == b.verdict and a.diagnosis.configuration == b.diagnosis.configuration
    assert [r.check for r in a.diagnosis.failed] == [r.check for r in b.diagnosis.failed]
    assert pose_error_deg(a.pose.R, a.pose.t, b.pose.R, b.pose.t) < 1e-9


@pytest.mark.parametrize("scene", ["biscuitbook", "breadcube", "game", "napiera"])
def test_adelaide_correspondences_give_one_verdict_in_any_order(shared_data, scene):
    from scipy.io import loadmat

    path = shared_data / "multimotion" / "adelaide_rmf" / f"{scene}.mat"
    if not path.exists():
        pytest.skip(f"{path} not available")
    data = loadmat(path)
    img1, img2 = (np.ascontiguousarray(data[k][..., ::-1]) for k in ("img1", "img2"))  # RGB -> BGR
    pts = np.asarray(data["data"], dtype=np.float64)
    pts1, pts2 = pts[0:2].T, pts[3:5].T
    seen = set()
    for k in range(4):
        order = np.arange(len(pts1)) if k == 0 else np.random.default_rng(k).permutation(len(pts1))
        result = analyze(img1, img2, matches=(pts1[order], pts2[order]))
        failed = tuple(r.check for r in result.diagnosis.failed)
        seen.add((result.verdict, result.diagnosis.configuration, failed))
    assert len(seen) == 1, seen


def test_cli_no_escalate_keeps_one_attempt(tmp_path, rendered_pair):
    import subprocess
    import sys
    from pathlib import Path

    cv2.imwrite(str(tmp_path / "a.png"), rendered_pair.image1)
    cv2.imwrite(str(tmp_path / "b.png"), rendered_pair.image2)
    K = rendered_pair.K
    exe = Path(sys.executable).parent / "epipolar"
    args = [str(exe), "analyze", str(tmp_path / "a.png"), str(tmp_path / "b.png"), "--quiet"]
    args += [
        "--K",
        f"{K[0, 0]},{K[1, 1]},{K[0, 2]},{K[1, 2]}",
        "--max-features",
        "60",
        "--max-image-side",
        "128",
    ]
    attempts = []
    for flag, name in (("--escalate", "on.json"), ("--no-escalate", "off.json")):
        done = subprocess.run([*args, flag, "--json", str(tmp_path / name)], capture_output=True, text=True)
        assert done.returncode in (0, 1), done.stderr
        attempts.append(json.loads((tmp_path / name).read_text())["diagnosis"]["attempts"])
    assert len(attempts[0]) >= 2 and attempts[1] == []


def test_a_plane_at_its_bound_is_not_made_reliable_by_a_finer_look(shared_data):
    # graf1/graf3 (a planar wall): at 512 px H keeps 86 % of F's inliers (planar, within 3 sd of
    # 0.8); at full resolution 84 % with enough matches off H to pass, still within 3 sd. The
    # attempts disagree and the finer one is still undecided: the cautious verdict stands.
    folder = shared_data / "homography" / "opencv_planar_homography"
    result = analyze(folder / "graf1.png", folder / "graf3.png")
    attempts = result.diagnosis.attempts
    assert result.verdict == "unreliable" and result.diagnosis.configuration == "planar_or_panoramic"
    if len(attempts) > 1:
        assert attempts[-1]["escalate_because"] and next(a for a in attempts if a["chosen"]) is attempts[0]


def test_attempt_lines_say_why_a_less_supported_attempt_is_the_result():
    from epipolar.wording import attempt_lines

    # graf (homogr) at 512 px and full resolution: the coarse "planar" stands by caution.
    common = {"failed": [], "working_size": [800, 640]}
    coarse = {**common, "changes": {"max_image_side": 512, "max_features": 2000}, "verdict": "unreliable",
              "configuration": "planar_or_panoramic", "num_inliers": 301, "num_matches": 378, "chosen": True,
              "escalate_because": ["homography: failed within 3 sd = 0.069 of 0.8"]}  # fmt: skip
    fine = {**common, "changes": {"max_image_side": None, "max_features": 4000}, "verdict": "reliable",
            "configuration": "uncalibrated", "num_inliers": 430, "num_matches": 635, "chosen": False,
            "escalate_because": ["homography: passed within 3 sd = 0.071 of 0.8"]}  # fmt: skip
    first, second = attempt_lines([coarse, fine], 800)
    assert "<- the result (the most cautious:" in first and "<- the result" not in second
    assert second.startswith("attempt 2 (--max-image-side 800, --max-features 4000): reliable, uncalibrated")
    # Kept on support: no such note.
    (only,) = attempt_lines([{**fine, "chosen": True}], 800)
    assert "<- the result" in only and "most cautious" not in only


def test_near_bound_is_three_sd_of_each_measurement(rendered_pair):
    import math

    from epipolar.escalation import near_bound
    from epipolar.results import Reason

    p = rendered_pair
    result = analyze(p.image1, p.image2, p.K)
    n = result.diagnosis.metrics["num_matches"]
    # Inlier counts: Poisson sd of the "weak" count (50): 50 + 3 sqrt(50) = 71.2.
    assert near_bound(Reason("enough_inliers", 70, 15, True, ""), result)
    assert near_bound(Reason("enough_inliers", 72, 15, True, ""), result) is None
    # Ratios: binomial sd of the bound over the denominator.
    sd = math.sqrt(0.25 * 0.75 / n)
    assert near_bound(Reason("inlier_ratio", 0.25 + 2.9 * sd, 0.25, True, ""), result)
    assert near_bound(Reason("inlier_ratio", 0.25 + 3.1 * sd, 0.25, True, ""), result) is None
    # Angles: sqrt(2) working pixels seen from the focal length.
    noise = math.degrees(math.sqrt(2) * result.models["E"].threshold_px / 700.0)
    assert near_bound(Reason("parallax", 1.0 + 2.9 * noise, 1.0, True, ""), result)
    assert near_bound(Reason("parallax", 1.0 + 3.1 * noise, 1.0, True, ""), result) is None
    assert near_bound(Reason("pose_uncertainty", 0.34, 1.0, True, ""), result)
    assert near_bound(Reason("pose_uncertainty", 0.3, 1.0, True, ""), result) is None
    # Unknown checks and checks without numbers never trigger.
    assert near_bound(Reason("a_new_check", 0.5, 0.5, True, ""), result) is None
    assert near_bound(Reason("parallax", None, 1.0, None, ""), result) is None
    # A failed count always triggers, and its line says so in words (not "within any count").
    from dataclasses import replace

    from epipolar.escalation import triggers

    few = replace(result.diagnosis, reasons=(Reason("enough_inliers", 12, 15, False, ""),))
    assert triggers(replace(result, diagnosis=few)) == [
        "enough_inliers: failed (12 of 15; more features can find more)"
    ]


def test_homography_share_near_its_bound_is_moot_when_off_plane_inliers_show_depth(rendered_pair):
    # The planar label needs H's share above 0.8 AND few off-plane inliers: 60 of 300 off H clear
    # both the count (15 + 3 sqrt(15) = 26.6) and the share (0.1 + 3 sqrt(0.09 / 300) = 0.152) bounds,
    # so a share of 0.8 within its noise is no reason to look again; 20 off H (6.7 %) is not clear.
    from dataclasses import replace

    from epipolar.escalation import near_bound
    from epipolar.results import Reason

    result = analyze(rendered_pair.image1, rendered_pair.image2, rendered_pair.K)

    def with_off_plane(off: int, n: int):
        metrics = {**result.diagnosis.metrics, "off_plane_inliers": off, "off_plane_share": off / n}
        return replace(result, diagnosis=replace(result.diagnosis, metrics=metrics))

    at_bound = Reason("homography", 0.79, 0.8, True, "")
    assert near_bound(at_bound, with_off_plane(60, 300)) is None
    assert near_bound(at_bound, with_off_plane(20, 300))
    assert near_bound(Reason("homography", 0.5, 0.8, True, ""), with_off_plane(20, 300)) is None


def test_a_coarse_attempt_weak_on_a_question_the_finer_one_settled_does_not_hold_it_back(rendered_pair):
    # 35 inliers at 512 px (weak: fewer than 50), 137 at 1024 px (reliable) whose one trigger is
    # another check: the finer attempt answers. When the finer one is still near the bound of the
    # check the coarse one failed, or its configuration is still thin, the cautious coarse one stands.
    from dataclasses import replace

    from epipolar.escalation import best_supported
    from epipolar.results import Reason

    result = analyze(rendered_pair.image1, rendered_pair.image2, rendered_pair.K)
    assert result.verdict == "reliable"

    def attempt(verdict: str, inliers: int, *failed: str):
        reasons = tuple(Reason(name, 1.0, 2.0, False, "") for name in failed)
        metrics = {**result.diagnosis.metrics, "num_inliers": inliers}
        diagnosis = replace(result.diagnosis, verdict=verdict, metrics=metrics, reasons=reasons)
        return replace(result, diagnosis=diagnosis)

    coarse, fine = attempt("weak", 35, "enough_inliers"), attempt("reliable", 137)
    assert best_supported([coarse, fine], [["enough_inliers: any"], ["pose_uncertainty: 3 x its sd"]]) == 1
    assert best_supported([coarse, fine], [["enough_inliers: any"], ["enough_inliers: 3 sd"]]) == 0
    assert best_supported([coarse, fine], [["enough_inliers: any"], ["configuration: insufficient"]]) == 0
    assert best_supported([coarse, fine], [["enough_inliers: any"], []]) == 1


def test_affine_views_only_when_matching_failed_at_every_side(rendered_pair):
    # Resolution did not fix matching on textured images: a viewpoint past SIFT's tilt is what is left.
    from dataclasses import replace

    from epipolar.config import AnalyzeOptions
    from epipolar.escalation import affine
    from epipolar.results import Reason

    result = analyze(rendered_pair.image1, rendered_pair.image2, rendered_pair.K)

    def matching(passed: bool | None):
        reasons = (*result.diagnosis.reasons, Reason("matching", 0.01, 0.05, passed, ""))
        return replace(result, diagnosis=replace(result.diagnosis, reasons=reasons))

    opts = AnalyzeOptions()
    simulated = affine(opts, [matching(False), matching(False)])
    assert simulated == replace(opts, features="asift")
    assert affine(opts, [result]) is None
    assert affine(opts, [matching(None), matching(False)]) is None  # not judged at the first side
    assert affine(opts, [matching(True), matching(False)]) is None
    assert affine(replace(opts, features="orb"), [matching(False)]) is None  # no affine variant


def test_twice_the_budget_only_at_full_resolution_when_an_image_filled_it(rendered_pair):
    from dataclasses import replace

    from epipolar.config import AnalyzeOptions
    from epipolar.escalation import richer

    result = analyze(rendered_pair.image1, rendered_pair.image2, rendered_pair.K)
    size = tuple(result.inputs["size1"])

    def with_keypoints(n: int):
        counts = {**result.matches.counts, "keypoints1": n, "keypoints2": n // 2}
        return replace(result, matches=replace(result.matches, counts=counts))

    full = AnalyzeOptions(max_image_side=None, max_features=4000)
    assert richer(full, with_keypoints(4000), (size, size)) == replace(full, max_features=8000)
    assert richer(full, with_keypoints(3999), (size, size)) is None  # every feature was kept
    coarse = AnalyzeOptions(max_image_side=max(size) // 2, max_features=4000)
    assert richer(coarse, with_keypoints(4000), (size, size)) is None  # a finer side comes first
    top = AnalyzeOptions(max_image_side=None, max_features=32000)
    assert richer(top, with_keypoints(32000), (size, size)) is None


def test_a_learned_matchers_finer_look_keeps_its_trained_budget():
    from dataclasses import replace

    from epipolar.config import PRESETS, AnalyzeOptions
    from epipolar.escalation import finer, richer

    sizes = ((4000, 3000), (4000, 3000))
    learned = replace(PRESETS["learned"], max_image_side=1024)
    assert finer(learned, sizes) == replace(learned, max_image_side=2048)  # more pixels, same keypoints
    classical = AnalyzeOptions(max_image_side=1024, max_features=4000)
    assert finer(classical, sizes) == replace(classical, max_image_side=2048, max_features=8000)
    # At full resolution with its budget filled, no "richer" attempt either (the result is not read
    # before the budget is, so None stands in for it).
    assert richer(replace(learned, max_image_side=None), None, sizes) is None
