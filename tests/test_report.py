"""The HTML report without a browser: content, escaping, self-containment, figures, the CLI."""

import base64
import dataclasses
import hashlib
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

import epipolar
from epipolar.errors import InputError
from epipolar.geometry import normalize_up_to_scale
from epipolar.report import build_report, collect_figures, write_figures
from epipolar.report.html import MAX_FIGURE_WIDTH, _status
from epipolar.results import Reason

EPIPOLAR = shutil.which("epipolar", path=str(Path(sys.executable).parent)) or "epipolar"


def run(*args, cwd=None):
    env = dict(os.environ, COLUMNS="160")
    return subprocess.run(
        [EPIPOLAR, *map(str, args)], capture_output=True, text=True, cwd=cwd, env=env, timeout=300
    )


@pytest.fixture(scope="module")
def analyzed(rendered_pair):
    result = epipolar.analyze(rendered_pair.image1, rendered_pair.image2, rendered_pair.K)
    return result, rendered_pair


def page_data(html):
    match = re.search(r'<script type="application/json" id="epipolar-data">(.*?)</script>', html, re.S)
    return json.loads(match.group(1))


def test_report_is_self_contained_and_its_one_script_is_allowed_by_hash(analyzed):
    result, pair = analyzed
    html = build_report(result, pair.image1, pair.image2)
    # Every src / href is a data: URI; nothing points anywhere else.
    for url in re.findall(r'(?:src|href)="([^"]*)"', html):
        assert url.startswith("data:"), url[:60]
    assert "@import" not in html and "url(" not in html
    scripts = re.findall(r"<script>(.*?)</script>", html, re.S)
    assert len(scripts) == 1
    digest = base64.b64encode(hashlib.sha256(scripts[0].encode()).digest()).decode()
    csp = re.search(r'http-equiv="Content-Security-Policy" content="([^"]*)"', html).group(1)
    assert "default-src 'none'" in csp and f"script-src 'sha256-{digest}'" in csp


def test_report_shows_verdict_checks_metrics_and_pictures(analyzed):
    result, pair = analyzed
    html = build_report(result, pair.image1, pair.image2)
    assert 'class="banner reliable"' in html and "RELIABLE" in html
    for reason in result.diagnosis.reasons:
        assert f"<td>{reason.check}</td>" in html
    for name in result.diagnosis.metrics:
        assert f"<td>{name}</td>" in html
    for key in ("matches", "epilines", "coverage", "depth", "residuals"):
        assert f'id="figure-{key}"' in html
    assert 'id="view3d"' in html and 'id="stereo"' not in html


def test_page_data_has_F_scales_matches_and_the_scene(analyzed):
    result, pair = analyzed
    html = build_report(result, pair.image1, pair.image2, explorer_width=400)
    data = page_data(html)
    F = np.array(data["F"])
    E_as_F = np.linalg.inv(pair.K).T @ result.E @ np.linalg.inv(pair.K)
    np.testing.assert_allclose(normalize_up_to_scale(F), normalize_up_to_scale(E_as_F), atol=1e-12)
    h, w = pair.image1.shape[:2]
    image = data["images"][0]
    assert (image["width"], image["height"]) == (w, h) and image["displayWidth"] == 400
    assert image["scale"] == [400 / w, image["displayHeight"] / h]
    decoded = cv2.imdecode(np.frombuffer(base64.b64decode(image["src"].split(",", 1)[1]), np.uint8), 1)
    assert decoded.shape[:2] == (image["displayHeight"], image["displayWidth"])
    assert len(data["matches"]["pts1"]) == 2 * len(result.matches)
    assert sum(data["matches"]["inliers"]) == result.models["E"].num_inliers
    scene = data["scene"]
    assert len(scene["xyz"]) == 3 * result.pose.num_valid and len(scene["rgb"]) == len(scene["xyz"])
    centre2 = np.array(scene["cameras"][1]["C"])
    np.testing.assert_allclose(centre2, -result.pose.R.T @ result.pose.t, atol=1e-12)


def test_pictures_in_the_page_are_small_jpegs(analyzed):
    result, pair = analyzed
    html = build_report(result, pair.image1, pair.image2)
    for uri in re.findall(r'<img src="(data:[^"]*)"', html):
        mime, payload = uri[5:].split(";base64,")
        assert mime in ("image/jpeg", "image/png")
        image = cv2.imdecode(np.frombuffer(base64.b64decode(payload), np.uint8), 1)
        assert image.shape[1] <= MAX_FIGURE_WIDTH


def test_new_checks_and_metrics_show_without_template_changes(analyzed):
    result, pair = analyzed
    extra = Reason("brand_new_check", 0.25, 0.5, False, "A check added later failed.", "warn")
    diagnosis = dataclasses.replace(
        result.diagnosis,
        verdict="weak",
        metrics={**result.diagnosis.metrics, "brand_new_metric": 1.5},
        reasons=(*result.diagnosis.reasons, extra),
        actions=("Do something else.",),
    )
    html = build_report(dataclasses.replace(result, diagnosis=diagnosis), pair.image1, pair.image2)
    assert 'class="banner weak"' in html and "Do something else." in html
    assert '<tr class="warning"><td>brand_new_check</td>' in html
    assert "<td>brand_new_metric</td>" in html
    # A failed check is listed in the banner with its message.
    banner = html[html.index('id="verdict"') : html.index('id="explorer"')]
    assert "brand_new_check" in banner and "A check added later failed." in banner


def test_status_of_a_reason_from_passed_severity_or_status():
    assert _status({"passed": True}) == "passed"
    assert _status({"passed": None}) == "skipped"
    assert _status({"passed": False, "severity": "fail"}) == "failed"
    assert _status({"passed": False, "severity": "warn"}) == "warning"
    assert _status({"passed": None, "status": "skipped"}) == "skipped"
    assert _status({"passed": False, "status": "failed", "severity": "warn"}) == "warning"


def test_names_are_escaped(analyzed):
    result, pair = analyzed
    evil = "<script>window.pwned = 1</script>"
    html = build_report(result, pair.image1, pair.image2, names=(evil, "b.png"), title=evil)
    assert evil not in html and "&lt;script&gt;window.pwned = 1&lt;/script&gt;" in html
    assert len(re.findall(r"<script", html)) == 2  # the data block and the one script


def test_every_user_string_is_escaped_camera_names_and_notes_included(rendered_pair):
    """Camera names come from calibration files (ROS ``camera_name``): they reach the page escaped."""
    evil = '<img src=x onerror="window.pwned=1"></script><script>window.pwned=2</script>'
    camera = epipolar.Camera(rendered_pair.K, name=evil)
    result = epipolar.analyze(rendered_pair.image1, rendered_pair.image2, camera)
    html = build_report(
        result, rendered_pair.image1, rendered_pair.image2, names=(evil, evil), title=evil, stereo_note=evil,
        rectified=(rendered_pair.image1, rendered_pair.image1), disparity=np.zeros((8, 8), np.float32),
    )  # fmt: skip
    assert "<img src=x" not in html and "window.pwned=2</script>" not in html
    assert len(re.findall(r"<script", html)) == 2  # the data block and the one script
    data = re.search(r'<script type="application/json" id="epipolar-data">(.*?)</script>', html, re.S)
    assert "</script" not in data.group(1).lower()  # tojson escapes "<" inside the data block


def test_stereo_section_when_given(analyzed, motorcycle):
    result, pair = analyzed
    html = build_report(
        result,
        pair.image1,
        pair.image2,
        rectified=(motorcycle.left, motorcycle.right),
        disparity=motorcycle.disparity,
        stereo_note="Ground truth.",
    )
    assert 'id="stereo"' in html and 'id="figure-rectified"' in html and 'id="figure-disparity"' in html
    assert "Ground truth." in html
    with pytest.raises(InputError, match="rectified"):
        build_report(result, pair.image1, pair.image2, rectified=motorcycle.left)


def test_uncalibrated_report_has_no_scene_and_uses_F(rendered_pair):
    result = epipolar.analyze(rendered_pair.image1, rendered_pair.image2)
    html = build_report(result, rendered_pair.image1, rendered_pair.image2)
    data = page_data(html)
    assert data["model"] == "F" and data["scene"] is None and 'id="view3d"' not in html
    np.testing.assert_allclose(np.array(data["F"]), result.F, atol=1e-15)


def test_report_without_any_model(rendered_pair):
    blank = np.full((120, 160, 3), 90, dtype=np.uint8)
    result = epipolar.analyze(blank, blank)
    html = build_report(result, blank, blank)
    assert 'class="banner unreliable"' in html and page_data(html)["F"] is None
    assert "No model was estimated" in html


def test_write_figures_writes_pngs(analyzed, tmp_path):
    result, pair = analyzed
    figures = collect_figures(result, pair.image1, pair.image2)
    paths = write_figures(tmp_path / "figs", figures)
    names = ["coverage.png", "depth.png", "epilines.png", "matches.png", "residuals.png"]
    assert sorted(p.name for p in paths) == names
    for path in paths:
        assert cv2.imread(str(path)).shape == figures[path.stem].shape
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(InputError, match="^folder: cannot create"):  # the argument; the CLI says --figures
        write_figures(blocker / "sub", figures)


@pytest.fixture(scope="module")
def pair_files(tmp_path_factory, rendered_pair):
    folder = tmp_path_factory.mktemp("pair")
    cv2.imwrite(str(folder / "a.png"), rendered_pair.image1)
    cv2.imwrite(str(folder / "b.png"), rendered_pair.image2)
    K = rendered_pair.K
    return folder, f"{K[0, 0]},{K[1, 1]},{K[0, 2]},{K[1, 2]}"


def test_cli_report_and_figures(pair_files, tmp_path):
    folder, K = pair_files
    out = tmp_path / "r.html"
    proc = run("report", folder / "a.png", folder / "b.png", "--K", K, "-o", out, "--figures", tmp_path / "f")
    assert proc.returncode == 0, proc.stderr
    assert "RELIABLE" in proc.stdout and "wrote" in proc.stdout
    html = out.read_text()
    assert "a.png" in html and 'class="banner reliable"' in html
    assert sorted(p.name for p in (tmp_path / "f").iterdir()) == [
        "coverage.png",
        "depth.png",
        "epilines.png",
        "matches.png",
        "residuals.png",
    ]


def test_cli_analyze_report_option_keeps_json_on_stdout(pair_files, tmp_path):
    folder, K = pair_files
    out = tmp_path / "r.html"
    proc = run("analyze", folder / "a.png", folder / "b.png", "--K", K, "--json", "-", "--report", out)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["verdict"] == "reliable"
    assert out.stat().st_size > 10_000 and "wrote" in proc.stderr


def test_cli_gate_and_bad_outputs(pair_files, tmp_path):
    folder, K = pair_files
    proc = run("report", folder / "a.png", folder / "a.png", "-o", tmp_path / "same.html", "-q")
    assert proc.returncode == 1 and (tmp_path / "same.html").exists()
    proc = run("report", folder / "a.png", folder / "b.png", "-o", tmp_path / "missing" / "r.html")
    assert proc.returncode == 2 and "--output" in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    blocker = tmp_path / "file.txt"
    blocker.write_text("x")
    proc = run("analyze", folder / "a.png", folder / "b.png", "--figures", blocker)
    assert proc.returncode == 2 and "--figures" in proc.stderr
    proc = run("analyze", folder / "a.png", folder / "b.png", "-q", "--figures", blocker / "sub")
    assert proc.returncode == 2 and proc.stderr.startswith("error: --figures: cannot create")
    proc = run("analyze", folder / "a.png", folder / "b.png", "--report", tmp_path)
    assert proc.returncode == 2 and "--report" in proc.stderr


def test_demo_writes_a_report_with_the_stereo_section(tmp_path):
    proc = run("demo", "--output", tmp_path / "out")
    assert proc.returncode == 0, proc.stderr
    html = (tmp_path / "out" / "report.html").read_text()
    assert 'class="banner reliable"' in html and 'id="stereo"' in html and 'id="figure-disparity"' in html
    assert "Motorcycle im0 (left)" in html


def test_report_bad_options(analyzed):
    result, pair = analyzed
    with pytest.raises(InputError, match="explorer_width"):
        build_report(result, pair.image1, pair.image2, explorer_width=0)
    with pytest.raises(InputError, match="image1"):
        build_report(result, "missing.png", pair.image2)


def test_images_of_another_size_than_the_result_are_refused(analyzed):
    result, pair = analyzed
    with pytest.raises(InputError, match="image1: the result was computed on a"):
        build_report(result, pair.image1[:100, :100], pair.image2)
