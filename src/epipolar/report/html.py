"""Build the report: figures, page data (F, matches, points, cameras) and the jinja2 template."""

from __future__ import annotations

import base64
import hashlib
from importlib import resources
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from jinja2 import Environment
from markupsafe import Markup

from epipolar import __version__
from epipolar.errors import InputError
from epipolar.io import atomic
from epipolar.io.images import load_image
from epipolar.results import TwoViewResult, jsonify
from epipolar.viz import draw_disparity, draw_rectified_pair, result_figures
from epipolar.viz._common import as_bgr, check_int, fit_width
from epipolar.viz.twoview import display_model
from epipolar.wording import attempt_lines, longest_side, phrase

#: Widest picture in the page, px; the explorer's images are smaller still (two side by side).
MAX_FIGURE_WIDTH = 1600
EXPLORER_WIDTH = 1000
#: Most 3D points sent to the page (a seeded sample beyond), to keep it small and fast.
MAX_POINTS3D = 5000
JPEG_QUALITY = 85

_CAPTIONS = {
    "matches": "Matches: inliers green, outliers red (lines for a sample).",
    "epilines": "Epipolar lines of a sample of inliers: each point should sit on the line of its colour.",
    "coverage": "Inlier coverage of image 1: inliers per cell; red cells have none.",
    "depth": "Depth evidence in image 2: inliers on the homography (green) and clearly off it (orange, "
    "joined to where the plane puts them). Only the orange ones fix F's epipole (+, where their lines "
    "meet); the outline is the region they cover.",
    "residuals": "Residuals of all matches under the model, with the inlier threshold.",
    "rectified": "Rectified pair: a scene point must lie on the same row in both images.",
    "disparity": "Disparity (px); black = no value.",
}


def collect_figures(
    result: TwoViewResult,
    image1: Any,
    image2: Any,
    *,
    rectified: tuple[np.ndarray, np.ndarray] | None = None,
    disparity: np.ndarray | None = None,
) -> dict[str, np.ndarray]:
    """Every picture of the report by name (BGR uint8): the two-view ones and, when given, stereo ones.

    Args:
        result: what ``analyze`` returned for ``image1``, ``image2`` (paths or arrays).
        rectified: (left, right) rectified images, drawn with horizontal guide lines.
        disparity: (H, W) float disparity in px, NaN where invalid.
    """
    img1, img2 = load_image(image1, "image1"), load_image(image2, "image2")
    figures = result_figures(result, img1, img2)
    if rectified is not None:
        if not (isinstance(rectified, (tuple, list)) and len(rectified) == 2):
            raise InputError("rectified: expected a (left, right) pair of images")
        figures["rectified"] = draw_rectified_pair(rectified[0], rectified[1])
    if disparity is not None:
        figures["disparity"] = draw_disparity(disparity)
    return figures


def write_figures(folder: str | Path, figures: dict[str, np.ndarray]) -> list[Path]:
    """Write each figure as ``folder/NAME.png`` (the folder is created); returns the paths."""
    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"folder: cannot create {folder}: {exc.strerror or exc}") from None
    paths = []
    for name, image in figures.items():
        path = folder / f"{name}.png"
        ok, data = cv2.imencode(".png", image)
        if not ok:
            raise InputError(f"figures: could not encode {name}")
        paths.append(atomic.write_bytes(path, data.tobytes(), "folder"))
    return paths


def _data_uri(image: np.ndarray, fmt: str = ".jpg") -> str:
    params = [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY] if fmt == ".jpg" else []
    ok, data = cv2.imencode(fmt, image, params)
    if not ok:  # pragma: no cover - OpenCV encodes any uint8 BGR image
        raise InputError(f"could not encode an image as {fmt}")
    mime = "image/jpeg" if fmt == ".jpg" else "image/png"
    return f"data:{mime};base64,{base64.b64encode(data.tobytes()).decode('ascii')}"


def _explorer_image(image: np.ndarray, name: str, max_width: int) -> dict[str, Any]:
    small, scale = fit_width(image, max_width)
    return {
        "name": name,
        "width": int(image.shape[1]),
        "height": int(image.shape[0]),
        "displayWidth": int(small.shape[1]),
        "displayHeight": int(small.shape[0]),
        # u = s (x + 0.5) - 0.5 per axis (docs/conventions.md); the page maps clicks back with it.
        "scale": [float(scale[0]), float(scale[1])],
        "src": _data_uri(small),
    }


def _points_and_cameras(result: TwoViewResult, image1: np.ndarray) -> dict[str, Any] | None:
    pose = result.pose
    if pose is None or result.inputs.get("camera1") is None:
        return None
    valid = np.asarray(pose.valid)
    xyz = np.asarray(pose.points3d)[valid]
    index = np.asarray(pose.point_indices)[valid]
    if len(xyz) > MAX_POINTS3D:
        keep = np.sort(np.random.default_rng(0).choice(len(xyz), MAX_POINTS3D, replace=False))
        xyz, index = xyz[keep], index[keep]
    pts = np.asarray(result.matches.pts1)[index] if len(index) else np.zeros((0, 2))
    h, w = image1.shape[:2]
    cols = np.clip(np.round(pts[:, 0]).astype(int), 0, w - 1)
    rows = np.clip(np.round(pts[:, 1]).astype(int), 0, h - 1)
    bgr = image1[rows, cols] if image1.ndim == 3 else np.repeat(image1[rows, cols][:, None], 3, axis=1)
    R, t = np.asarray(pose.R), np.asarray(pose.t)
    cams = []
    for key, world_from_cam, centre in (
        ("camera1", np.eye(3), np.zeros(3)),
        ("camera2", R.T, -R.T @ t),  # camera 2's centre in the camera-1 frame is -R^T t
    ):
        cam = result.inputs[key]
        size = cam.get("image_size") or result.inputs["size1" if key == "camera1" else "size2"]
        cams.append({"K": cam["K"], "size": size, "R": world_from_cam, "C": centre})
    return {
        "xyz": np.round(xyz, 5).reshape(-1),
        # Lifted towards white so that dark surfaces stay visible on the view's dark background.
        "rgb": np.round(80 + 0.7 * bgr[:, ::-1].astype(np.float64)).astype(int).reshape(-1)
        if len(bgr)
        else [],
        "cameras": cams,
        "R": R,
        "t": t,
    }


def _status(reason: dict[str, Any]) -> str:
    """passed / failed / warning / skipped, from an explicit ``status`` or from passed + severity."""
    status = reason.get("status")
    if isinstance(status, str) and status:
        if status == "failed" and reason.get("severity") == "warn":
            return "warning"
        return status
    passed = reason.get("passed")
    if passed is None:
        return "skipped"
    if passed:
        return "passed"
    return "warning" if reason.get("severity") == "warn" else "failed"


def _fmt(value: Any) -> str:
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def _page_data(
    result: TwoViewResult, img1: np.ndarray, img2: np.ndarray, names: tuple[str, str], max_width: int
) -> dict[str, Any]:
    F, fit = display_model(result)
    m = result.matches
    inliers = np.zeros(len(m), dtype=bool)
    if fit is not None and np.asarray(fit.inliers).shape == (len(m),):
        inliers = np.asarray(fit.inliers)
    return jsonify(
        {
            "version": __version__,
            "F": F,
            "model": None if fit is None else fit.kind,
            "thresholdPx": None if fit is None else fit.threshold_px,
            "images": [
                _explorer_image(img1, names[0], max_width),
                _explorer_image(img2, names[1], max_width),
            ],
            "matches": {
                "pts1": np.round(np.asarray(m.pts1), 3).reshape(-1),
                "pts2": np.round(np.asarray(m.pts2), 3).reshape(-1),
                "inliers": inliers.astype(np.uint8),
            },
            "scene": _points_and_cameras(result, img1),
        }
    )


def _environment() -> Environment:
    env = Environment(autoescape=True, trim_blocks=True, lstrip_blocks=True, keep_trailing_newline=True)
    env.filters["fmt"] = _fmt
    return env


def _resource(name: str) -> str:
    return resources.files("epipolar.report").joinpath(name).read_text(encoding="utf-8")


def _images_of(result: TwoViewResult, image1: Any, image2: Any) -> tuple[np.ndarray, np.ndarray]:
    """The two images as BGR arrays, refused unless they have the sizes ``result`` was computed on."""
    img1 = as_bgr(load_image(image1, "image1"), "image1")
    img2 = as_bgr(load_image(image2, "image2"), "image2")
    for name, image in (("image1", img1), ("image2", img2)):
        expected = result.inputs.get("size1" if name == "image1" else "size2")
        size = [image.shape[1], image.shape[0]]
        if expected is not None and list(expected) != size:
            raise InputError(
                f"{name}: the result was computed on a {expected[0]}x{expected[1]} image, got "
                f"{size[0]}x{size[1]}: pass the images given to analyze"
            )
    return img1, img2


def build_report(
    result: TwoViewResult,
    image1: Any,
    image2: Any,
    *,
    figures: dict[str, np.ndarray] | None = None,
    rectified: tuple[np.ndarray, np.ndarray] | None = None,
    disparity: np.ndarray | None = None,
    title: str | None = None,
    names: tuple[str, str] | None = None,
    stereo_note: str | None = None,
    explorer_width: int = EXPLORER_WIDTH,
) -> str:
    """The report of one analyzed pair as a single HTML document (a string).

    Args:
        result: what ``analyze`` returned for these images.
        image1, image2: the same images (paths or BGR / grey uint8 arrays).
        figures: pictures from :func:`collect_figures` when already computed (else made here).
        rectified, disparity: stereo results; when given the report has a stereo section with the
            rectified pair (guide lines) and the colour-mapped disparity.
        title: page title (default: the two image names).
        names: how to call the images (default: the paths given to ``analyze``).
        stereo_note: one sentence shown above the stereo pictures (e.g. where the disparity comes from).
        explorer_width: the explorer's images are downscaled to at most this width (px).

    The page's ``window.epipolarState`` exposes ``F`` (image-1 to image-2 lines in pixels of the
    images as given), each image's display ``scale`` and, after a click, the point, its epipolar line
    ``(a, b, c)`` with ``a^2 + b^2 = 1`` in original pixels and the drawn end points.
    """
    img1, img2 = _images_of(result, image1, image2)
    if figures is None:
        figures = collect_figures(result, img1, img2, rectified=rectified, disparity=disparity)
    if names is None:
        names = (str(result.inputs.get("image1", "image 1")), str(result.inputs.get("image2", "image 2")))
    names = (str(names[0]), str(names[1]))
    short = (Path(names[0]).name or names[0], Path(names[1]).name or names[1])
    summary = result.to_dict()
    pictures = []
    for key in ("matches", "epilines", "coverage", "depth", "residuals"):
        if key in figures:
            small, _ = fit_width(figures[key], MAX_FIGURE_WIDTH)
            fmt = ".png" if key == "residuals" else ".jpg"
            pictures.append({"key": key, "caption": _CAPTIONS[key], "src": _data_uri(small, fmt)})
    stereo = []
    for key in ("rectified", "disparity"):
        if key in figures:
            small, _ = fit_width(figures[key], MAX_FIGURE_WIDTH)
            stereo.append({"key": key, "caption": _CAPTIONS[key], "src": _data_uri(small)})
    reasons = []
    known = {"check", "value", "threshold", "passed", "severity", "message", "status"}
    for reason in summary["diagnosis"]["reasons"]:
        extra = {k: v for k, v in reason.items() if k not in known}
        reasons.append({**reason, "status": _status(reason), "extra": extra})
    script = _resource("report.js")
    script_hash = base64.b64encode(hashlib.sha256(script.encode("utf-8")).digest()).decode("ascii")
    template = _environment().from_string(_resource("template.html.j2"))
    return template.render(
        title=title or f"{short[0]} / {short[1]}",
        names=names,
        short=short,
        summary=summary,
        actions=[phrase(action, "cli") for action in result.diagnosis.actions],
        reasons=reasons,
        attempts=[
            {"text": line, "chosen": bool(a.get("chosen"))}
            for a, line in zip(
                result.diagnosis.attempts,
                attempt_lines(result.diagnosis.attempts, longest_side(result.inputs)),
                strict=True,
            )
        ],
        problems=[r for r in reasons if r["status"] in ("failed", "warning")],
        pictures=pictures,
        stereo=stereo,
        stereo_note=stereo_note,
        pose=result.pose,
        data=_page_data(result, img1, img2, short, check_int(explorer_width, "explorer_width", 16)),
        style=Markup(_resource("report.css")),
        script=Markup(script),
        script_hash=script_hash,
    )


def write_report(path: str | Path, result: TwoViewResult, image1: Any, image2: Any, **kwargs: Any) -> Path:
    """Write :func:`build_report` to ``path`` (UTF-8); returns the path."""
    path = Path(path)
    html = build_report(result, image1, image2, **kwargs)
    return atomic.write_text(path, html, "path")


def write_stereo_report(
    path: str | Path,
    left: np.ndarray,
    right: np.ndarray,
    disparity: np.ndarray,
    *,
    cameras: tuple[Any, Any] | None = None,
    names: tuple[str, str] | None = None,
    note: str | None = None,
) -> Path:
    """Report of a rectified stereo pair: its two-view geometry and verdict, plus the stereo section.

    Args:
        left, right: the rectified pair (BGR / grey uint8), the images the disparity belongs to.
        disparity: (H, W) float32 px of the left view, NaN where invalid.
        cameras: (left, right) ``Camera`` of the rectified pair when the calibration is known, so the
            report checks the calibrated geometry (E, pose, parallax); None for F only.
        names: how to call the images in the page.
        note: one sentence shown above the stereo pictures (range used, density ...).
    """
    from epipolar.twoview import analyze

    camera_left, camera_right = cameras if cameras is not None else (None, None)
    result = analyze(left, right, camera_left, camera_right)
    return write_report(
        path, result, left, right, rectified=(left, right), disparity=disparity, names=names, stereo_note=note
    )
