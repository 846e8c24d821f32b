"""The HTML report in a real browser: Debian's Chromium driven by Playwright (never a downloaded one).

Skipped when playwright or /usr/bin/chromium is missing, except in CI (CI=true), where that fails.
"""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

import epipolar
from epipolar.report import write_report
from epipolar.viz import display_model

CHROMIUM = "/usr/bin/chromium"
# Without the background-networking flags Chromium tries to reach the (closed) network on start.
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
EXPLORER_WIDTH = 410  # below the rendered images' width, so the page shows scaled JPEGs (sx != sy)
LINE_RGB = (255, 0, 255)
EPIPOLAR = shutil.which("epipolar", path=str(Path(sys.executable).parent)) or "epipolar"


def _skip_or_fail(reason):
    if os.environ.get("CI") == "true":
        pytest.fail(f"{reason}: CI must run the browser tests")
    pytest.skip(reason)


@pytest.fixture(scope="module")
def browser():
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        _skip_or_fail("playwright is not installed")
    if not Path(CHROMIUM).exists():
        _skip_or_fail(f"{CHROMIUM} is missing (apt-get install chromium)")
    with sync_playwright() as p:
        chromium = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS)
        yield chromium
        chromium.close()


@pytest.fixture(scope="module")
def report(tmp_path_factory, rendered_pair):
    result = epipolar.analyze(rendered_pair.image1, rendered_pair.image2, rendered_pair.K)
    path = tmp_path_factory.mktemp("report") / "report.html"
    write_report(path, result, rendered_pair.image1, rendered_pair.image2, explorer_width=EXPLORER_WIDTH)
    F, fit = display_model(result)
    return path, result, F, rendered_pair


class Page:
    """A loaded report with every console message, page error and request recorded."""

    def __init__(self, browser, path):
        self.url = Path(path).resolve().as_uri()
        self.page = browser.new_page(viewport={"width": 1280, "height": 800})
        self.page.set_default_timeout(20_000)
        self.errors, self.requests = [], []
        self.page.on("console", lambda m: self.errors.append(m.text) if m.type == "error" else None)
        self.page.on("pageerror", lambda e: self.errors.append(str(e)))
        self.page.on("request", lambda r: self.requests.append(r.url))
        self.page.goto(self.url)
        # A function, not an expression string: polling a string uses eval, which the page's CSP forbids.
        self.page.wait_for_function("() => window.epipolarState && window.epipolarState.ready")

    def state(self, expression="window.epipolarState"):
        return self.page.evaluate(f"JSON.parse(JSON.stringify({expression}))")

    def assert_clean(self):
        assert self.errors == []
        others = [u for u in self.requests if u != self.url and not u.startswith("data:")]
        assert others == []

    def canvas(self, i):
        """Client rectangle, canvas size and view transform of explorer canvas i (0 or 1)."""
        self.page.locator(f"#view{i + 1}").scroll_into_view_if_needed()
        return self.page.evaluate(
            """(i) => { const c = document.getElementById('view' + (i + 1));
                const r = c.getBoundingClientRect(); const v = window.epipolarState.views[i];
                return {left: r.left, top: r.top, width: r.width, height: r.height,
                        cw: c.width, ch: c.height, z: v.z, tx: v.tx, ty: v.ty}; }""",
            i,
        )

    def pixel(self, i, c):
        """RGB of the canvas pixel under continuous canvas coordinates c."""
        return self.page.evaluate(
            """([i, x, y]) => Array.from(document.getElementById('view' + (i + 1))
                .getContext('2d').getImageData(x, y, 1, 1).data.slice(0, 3))""",
            [i, int(np.floor(c[0])), int(np.floor(c[1]))],
        )

    def close(self):
        self.page.close()


@pytest.fixture
def page(browser, report):
    loaded = Page(browser, report[0])
    yield loaded
    loaded.close()


def scale_of(info, image):
    """Display scale found independently of the page's state: canvas size over the image's."""
    h, w = image.shape[:2]
    return np.array([info["cw"] / w, info["ch"] / h])


def to_canvas(info, scale, x):
    """Original pixel -> continuous canvas coordinates: display u = s (x + 0.5) - 0.5, c = z (u + 0.5) + t."""
    u = scale * (np.asarray(x, dtype=float) + 0.5) - 0.5
    return info["z"] * (u + 0.5) + np.array([info["tx"], info["ty"]])


def to_client(info, c):
    return info["left"] + c[0] * info["width"] / info["cw"], info["top"] + c[1] * info["height"] / info["ch"]


def true_line(F, i, x):
    v = np.array([x[0], x[1], 1.0])
    line = F @ v if i == 0 else F.T @ v
    return line / np.hypot(line[0], line[1])


def is_line_colour(rgb):
    return rgb[0] > 190 and rgb[1] < 90 and rgb[2] > 190


def click_and_check(page, F, images, i, x):
    """Click original pixel x of image i; check the line in the other image against F."""
    j = 1 - i
    info = page.canvas(i)
    page.page.mouse.click(*to_client(info, to_canvas(info, scale_of(info, images[i]), x)))
    last = page.state("window.epipolarState.last")
    assert last["source"] == i + 1 and last["target"] == j + 1
    point = np.array(last["point"])
    # Pointer events carry fractional coordinates: the page must recover the pixel almost exactly, so a
    # half-pixel slip between display and original coordinates (0.5 / s - 0.5 px here) fails.
    assert np.linalg.norm(point - x) < 0.05
    line = true_line(F, i, point)
    np.testing.assert_allclose(last["line"], line, atol=1e-6)
    # The drawn end points (display pixels of image j), mapped back with the scale seen from outside.
    other = page.canvas(j)
    s = scale_of(other, images[j])
    h, w = images[j].shape[:2]
    ends = (np.array(last["drawn"]) + 0.5) / s - 0.5
    assert ends.shape == (2, 2)
    for end in ends:
        assert abs(line @ [end[0], end[1], 1.0]) < 1.0
        assert min(abs(end[0] + 0.5), abs(end[0] - w + 0.5), abs(end[1] + 0.5), abs(end[1] - h + 0.5)) < 1.0
    return last, ends, other, s


def test_loads_with_no_console_error_and_no_request(page, report):
    path, result, F, _ = report
    state = page.state()
    assert state["ready"] and state["model"] == "E"
    np.testing.assert_array_equal(np.array(state["F"]), F)
    page.assert_clean()


def test_click_in_image1_draws_F_x_in_image2(page, report):
    _, result, F, pair = report
    images = (pair.image1, pair.image2)
    x = np.array([123.0, 87.0])
    last, ends, other, s = click_and_check(page, F, images, 0, x)
    # And the line is really painted there on the canvas (magenta, over the image).
    hits = [
        is_line_colour(page.pixel(1, to_canvas(other, s, ends[0] + f * (ends[1] - ends[0]))))
        for f in (0.2, 0.4, 0.6, 0.8)
    ]
    assert sum(hits) >= 3
    assert last["nearest"]["index"] >= 0 and np.isfinite(last["nearest"]["sampsonPx"])
    assert "epipolar line in image 2" in page.page.inner_text("#pick-info")
    page.assert_clean()


def test_click_in_image2_draws_F_transpose_x_in_image1(page, report):
    _, result, F, pair = report
    images = (pair.image1, pair.image2)
    last, ends, other, s = click_and_check(page, F, images, 1, np.array([301.0, 222.0]))
    hits = [
        is_line_colour(page.pixel(0, to_canvas(other, s, ends[0] + f * (ends[1] - ends[0]))))
        for f in (0.2, 0.4, 0.6, 0.8)
    ]
    assert sum(hits) >= 3
    page.assert_clean()


def test_nearest_match_and_its_sampson_distance(page, report):
    _, result, F, pair = report
    from epipolar.geometry import sampson_distance

    k = int(np.flatnonzero(result.models["E"].inliers)[10])
    x = result.matches.pts1[k]
    last, *_ = click_and_check(page, F, (pair.image1, pair.image2), 0, x)
    nearest = last["nearest"]
    assert nearest["index"] == k and nearest["inlier"] is True
    expected = sampson_distance(F, result.matches.pts1[k : k + 1], result.matches.pts2[k : k + 1])[0]
    assert abs(nearest["sampsonPx"] - expected) < 1e-3  # the page has points rounded to 1e-3 px


def test_zoom_keeps_lines_correct(page, report):
    _, result, F, pair = report
    images = (pair.image1, pair.image2)
    h, w = pair.image2.shape[:2]
    inliers = np.flatnonzero(result.models["E"].inliers)
    # The inlier whose image-2 point is nearest the middle: its line crosses the zoomed view there.
    k = int(inliers[np.argmin(np.linalg.norm(result.matches.pts2[inliers] - [w / 2, h / 2], axis=1))])
    for i, x in ((0, result.matches.pts1[k]), (1, result.matches.pts2[k])):
        info = page.canvas(i)
        page.page.mouse.move(*to_client(info, to_canvas(info, scale_of(info, images[i]), x)))
        page.page.mouse.wheel(0, -700)
        page.page.wait_for_function(f"() => window.epipolarState.views[{i}].z > 2.5")
    last, ends, other, s = click_and_check(page, F, images, 0, result.matches.pts1[k])
    assert other["z"] > 2.5
    # Where the zoomed canvas shows the line: the foot of x2_k on it, drawn under the zoom transform.
    line = np.array(last["line"])
    x2 = result.matches.pts2[k]
    foot = x2 - (line @ [x2[0], x2[1], 1.0]) * line[:2]
    c = to_canvas(other, s, foot)
    assert 0 <= c[0] < other["cw"] and 0 <= c[1] < other["ch"]
    assert is_line_colour(page.pixel(1, c))
    page.page.click("#reset-zoom")
    assert page.state("window.epipolarState.views") == [{"z": 1, "tx": 0, "ty": 0}] * 2
    page.assert_clean()


def snapshot(page, canvas_id):
    """The canvas as a lossless PNG data URI: equal strings, equal pixels."""
    return page.page.evaluate("(id) => document.getElementById(id).toDataURL('image/png')", canvas_id)


def count_pixels(page, canvas_id, rgb, tol, differ=False):
    """Pixels of a canvas within ``tol`` of ``rgb`` (or, with ``differ``, farther than ``tol``).

    Counted in the page: sending the pixels over would take seconds.
    """
    return page.page.evaluate(
        """([id, rgb, tol, differ]) => { const c = document.getElementById(id);
            const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data; let n = 0;
            for (let k = 0; k < d.length; k += 4) {
              const far = Math.max(Math.abs(d[k] - rgb[0]), Math.abs(d[k + 1] - rgb[1]),
                                   Math.abs(d[k + 2] - rgb[2])) > tol;
              if (far === differ) n++;
            }
            return n; }""",
        [canvas_id, list(rgb), tol, differ],
    )


def test_toggles(page):
    before = snapshot(page, "view1")
    green = (60, 207, 78)  # the inlier dots' colour
    dots = count_pixels(page, "view1", green, 25)
    assert dots > 100
    page.page.uncheck("#show-inliers")
    assert page.state("window.epipolarState.show.inliers") is False
    assert count_pixels(page, "view1", green, 25) < 0.3 * dots
    page.page.check("#show-inliers")
    assert snapshot(page, "view1") == before
    page.page.uncheck("#show-outliers")
    assert snapshot(page, "view1") != before
    page.page.check("#show-outliers")
    page.page.check("#show-epilines")
    assert page.state("window.epipolarState.show.epilines") is True
    assert snapshot(page, "view1") != before and snapshot(page, "view2") != before
    page.page.uncheck("#show-epilines")
    assert snapshot(page, "view1") == before
    page.assert_clean()


def test_3d_view_renders_and_rotates(page):
    background = (0x15, 0x17, 0x1A)
    assert count_pixels(page, "view3d", background, 0, differ=True) > 2000  # not blank
    first = snapshot(page, "view3d")
    page.page.locator("#view3d").scroll_into_view_if_needed()
    box = page.page.locator("#view3d").bounding_box()
    yaw = page.state("window.epipolarState.scene.view.yaw")
    page.page.mouse.move(box["x"] + 300, box["y"] + 200)
    page.page.mouse.down()
    page.page.mouse.move(box["x"] + 420, box["y"] + 240, steps=5)
    page.page.mouse.up()
    assert page.state("window.epipolarState.scene.view.yaw") != yaw
    assert snapshot(page, "view3d") != first
    distance = page.state("window.epipolarState.scene.view.dist")
    page.page.mouse.move(box["x"] + 500, box["y"] + 280)
    page.page.mouse.wheel(0, 300)
    page.page.wait_for_function(f"() => window.epipolarState.scene.view.dist > {distance}")
    page.assert_clean()


def test_screenshot_1280x800(page, tmp_path):
    page.page.evaluate("window.scrollTo(0, 0)")
    shot = tmp_path / "report.png"
    page.page.screenshot(path=str(shot))
    image = cv2.imread(str(shot))
    assert image.shape == (800, 1280, 3)
    assert image.std() > 10  # not a blank page


def test_script_in_a_file_name_is_shown_as_text(browser, tmp_path, rendered_pair):
    # A path that spells a script element: the folder is "<script>window.pwned=1;<" and the file
    # "script>.png", so the path reads "<script>window.pwned=1;</script>.png".
    folder = tmp_path / "<script>window.pwned=1;<"
    folder.mkdir()
    evil = folder / "script>.png"
    cv2.imwrite(str(tmp_path / "b.png"), rendered_pair.image2)
    ok, data = cv2.imencode(".png", rendered_pair.image1)
    evil.write_bytes(data.tobytes())
    out = tmp_path / "evil.html"
    proc = subprocess.run(
        [EPIPOLAR, "report", str(evil), str(tmp_path / "b.png"), "-o", str(out), "-q"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode in (0, 1), proc.stderr
    loaded = Page(browser, out)
    try:
        assert loaded.page.evaluate("typeof window.pwned") == "undefined"
        assert "<script>window.pwned=1;</script>.png" in loaded.page.text_content("#numbers")
        assert loaded.page.get_attribute("#name1", "title").endswith("<script>window.pwned=1;</script>.png")
        assert loaded.page.evaluate("document.scripts.length") == 2
        loaded.assert_clean()
    finally:
        loaded.close()


def test_page_without_a_model_or_points_still_works(browser, tmp_path):
    blank = np.full((120, 160, 3), 90, dtype=np.uint8)
    result = epipolar.analyze(blank, blank)
    path = write_report(tmp_path / "blank.html", result, blank, blank)
    loaded = Page(browser, path)
    try:
        assert loaded.state("window.epipolarState.F") is None
        info = loaded.canvas(0)
        loaded.page.mouse.click(*to_client(info, np.array([40.0, 30.0])))
        last = loaded.state("window.epipolarState.last")
        assert last["line"] is None and last["nearest"] is None
        assert loaded.page.locator("#view3d").count() == 0
        loaded.assert_clean()
    finally:
        loaded.close()
