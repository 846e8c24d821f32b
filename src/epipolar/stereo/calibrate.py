"""Calibrate one camera or a stereo rig from images of a chessboard or ChArUco board.

Steps: corners in every image (chessboard: ``findChessboardCorners`` then ``cornerSubPix`` 11x11;
ChArUco: ``cv2.aruco.CharucoDetector``, which refines its corners itself), ``calibrateCameraExtended``
per camera, rejection of outlier views, and for a rig ``stereoCalibrateExtended`` starting from the
two single-camera results (intrinsics refined too), with a second outlier pass on the stereo
per-view errors.

A view is an outlier when its RMS reprojection error exceeds ``max(OUTLIER_FACTOR * median,
OUTLIER_FLOOR_PX)``: a blurred or mis-detected board shows up as one view with several times the
others' error (OpenCV's own stereo sample set has one at 1.18 px beside a median of 0.19 px).
The worst view goes first and the fit is redone before judging the next one.
Object points are in the unit of ``square`` (metres when it is 0.025), so is the rig's T.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from epipolar.camera import Camera
from epipolar.errors import CalibrationError, InputError, OptionError
from epipolar.io.images import load_image, to_gray
from epipolar.stereo.rig import StereoRig

OUTLIER_FACTOR = 3.0
OUTLIER_FLOOR_PX = 0.5
MIN_VIEWS = 3
_SUBPIX = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 30, 1e-3)
_DICTIONARIES = {
    name[5:].lower(): getattr(cv2.aruco, name) for name in dir(cv2.aruco) if name.startswith("DICT_")
}


@dataclass(frozen=True)
class Board:
    """A calibration target.

    Attributes:
        cols, rows: chessboard: inner corners per row / column (a board of 10 x 7 squares is 9 x 6);
            ChArUco: squares per row / column.
        square: side of a square, in the unit the rig's T will have (e.g. metres).
        kind: ``"chessboard"`` or ``"charuco"``.
        marker: ChArUco marker side (same unit), default 0.75 square.
        dictionary: ChArUco ArUco dictionary name, e.g. ``"5x5_100"`` (OpenCV's ``DICT_5X5_100``).
    """

    cols: int
    rows: int
    square: float
    kind: str = "chessboard"
    marker: float | None = None
    dictionary: str = "5x5_100"

    def __post_init__(self) -> None:
        if self.kind not in ("chessboard", "charuco"):
            raise OptionError(f"board: expected kind 'chessboard' or 'charuco', got {self.kind!r}")
        if min(self.cols, self.rows) < 2 or not (self.square > 0):
            raise OptionError(
                f"board: expected at least 2x2 and a positive square, got {self.cols}x{self.rows}"
            )
        if self.kind == "charuco" and self.dictionary not in _DICTIONARIES:
            raise OptionError(f"dictionary: expected one of {sorted(_DICTIONARIES)}, got {self.dictionary!r}")

    @classmethod
    def parse(cls, text: str, square: float, kind: str = "chessboard", **kw) -> Board:
        """``"9x6"`` -> Board(9, 6, square)."""
        found = re.fullmatch(r"\s*(\d+)\s*[xX*]\s*(\d+)\s*", text or "")
        if not found:
            raise OptionError(f"board: expected COLSxROWS such as 9x6, got {text!r}")
        return cls(int(found.group(1)), int(found.group(2)), square, kind, **kw)

    def object_points(self) -> np.ndarray:
        """(cols * rows, 3) float32 chessboard corners in the board frame (z = 0), row-major."""
        grid = np.mgrid[0 : self.cols, 0 : self.rows].T.reshape(-1, 2)
        return np.hstack([grid, np.zeros((len(grid), 1))]).astype(np.float32) * np.float32(self.square)

    def charuco(self):
        dictionary = cv2.aruco.getPredefinedDictionary(_DICTIONARIES[self.dictionary])
        marker = self.marker if self.marker is not None else 0.75 * self.square
        return cv2.aruco.CharucoBoard((self.cols, self.rows), self.square, marker, dictionary)


@dataclass(frozen=True)
class Detection:
    """Board corners found in one image: ids (N,) int, object (N, 3) float32, image (N, 2) float32 px."""

    ids: np.ndarray
    object_points: np.ndarray
    image_points: np.ndarray


def detect_board(gray: np.ndarray, board: Board) -> Detection | None:
    """Corners of ``board`` in a (H, W) uint8 image with sub-pixel refinement; None when not found."""
    if board.kind == "chessboard":
        flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
        found, corners = cv2.findChessboardCorners(gray, (board.cols, board.rows), flags=flags)
        if not found:
            return None
        corners = cv2.cornerSubPix(gray, corners, (11, 11), (-1, -1), _SUBPIX)
        ids = np.arange(board.cols * board.rows)
        return Detection(ids, board.object_points(), corners.reshape(-1, 2).astype(np.float32))
    charuco = board.charuco()
    corners, ids, _, _ = cv2.aruco.CharucoDetector(charuco).detectBoard(gray)
    if corners is None or ids is None or len(ids) < 6:
        return None
    obj, img = charuco.matchImagePoints(corners, ids)
    return Detection(
        ids.reshape(-1), obj.reshape(-1, 3).astype(np.float32), img.reshape(-1, 2).astype(np.float32)
    )


@dataclass
class Views:
    """Board detections over a list of images (None where the board was not found)."""

    paths: list[Path]
    detections: list[Detection | None]
    image_size: tuple[int, int]


def detect_views(
    paths: Sequence[str | Path], board: Board, progress: Callable[[Path], None] | None = None
) -> Views:
    """Detect ``board`` in every image; all must have the same size. ``progress(path)`` after each."""
    paths = [Path(p) for p in paths]
    if not paths:
        raise InputError("images: no image files given (check the glob pattern)")
    detections, size = [], None
    for path in paths:
        gray = to_gray(load_image(path, str(path)))
        this = (gray.shape[1], gray.shape[0])
        if size is None:
            size = this
        elif this != size:
            raise InputError(
                f"{path}: size {this[0]}x{this[1]} differs from the first image's {size[0]}x{size[1]}"
            )
        detections.append(detect_board(gray, board))
        if progress is not None:
            progress(path)
    if not any(d is not None for d in detections):
        other = f"{board.rows}x{board.cols}"
        what = "inner corners" if board.kind == "chessboard" else "squares"
        raise CalibrationError(
            f"no {board.cols}x{board.rows} {board.kind} found in any of the {len(paths)} images tried: "
            f"is the board size right? --board counts {what} (a chessboard of 10x7 squares is 9x6); "
            f"try the other orientation --board {other}"
        )
    return Views(paths, detections, size)


@dataclass(frozen=True)
class CameraCalibration:
    """Result of :func:`calibrate_camera`.

    Attributes:
        camera: the calibrated Camera (K px, 5 distortion coefficients, image size).
        rms: RMS reprojection error over the kept views, px.
        per_view_rms: {image name: RMS px} of the kept views.
        rejected: {image name: RMS px} of the views rejected as outliers (error of the first fit).
        not_found: names of images without a detected board.
    """

    camera: Camera
    rms: float
    per_view_rms: dict[str, float]
    rejected: dict[str, float] = field(default_factory=dict)
    not_found: list[str] = field(default_factory=list)


def _outliers(errors: np.ndarray) -> np.ndarray:
    return errors > max(OUTLIER_FACTOR * float(np.median(errors)), OUTLIER_FLOOR_PX)


def _mono(obj, img, size):
    rms, K, dist, _, _, _, _, errors = cv2.calibrateCameraExtended(obj, img, size, None, None)
    return rms, K, dist, np.asarray(errors).reshape(-1)


def _need_views(count: int, what: str) -> None:
    if count < MIN_VIEWS:
        raise CalibrationError(f"{what}: {count} usable views, at least {MIN_VIEWS} are needed")


def calibrate_camera(views: Views, name: str = "camera") -> CameraCalibration:
    """Calibrate one camera from its board detections, rejecting outlier views once."""
    keep = [i for i, d in enumerate(views.detections) if d is not None]
    not_found = [views.paths[i].name for i, d in enumerate(views.detections) if d is None]
    _need_views(len(keep), name)
    obj = [views.detections[i].object_points for i in keep]
    img = [views.detections[i].image_points for i in keep]
    rms, K, dist, errors = _mono(obj, img, views.image_size)
    rejected: dict[str, float] = {}
    # Drop the worst view while it is an outlier: one bad view inflates the others' errors, so
    # rejecting every view above the bound of the first fit would take good views with it.
    while len(keep) > MIN_VIEWS:
        worst = int(np.argmax(errors))
        if not _outliers(errors)[worst]:
            break
        rejected[views.paths[keep[worst]].name] = float(errors[worst])
        del keep[worst], obj[worst], img[worst]
        rms, K, dist, errors = _mono(obj, img, views.image_size)
    camera = Camera(K, dist.reshape(-1), views.image_size, name)
    per_view = {views.paths[k].name: float(e) for k, e in zip(keep, errors, strict=True)}
    return CameraCalibration(camera, float(rms), per_view, rejected, not_found)


def _common(a: Detection, b: Detection) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    ids, ia, ib = np.intersect1d(a.ids, b.ids, return_indices=True)
    return a.object_points[ia], a.image_points[ia], b.image_points[ib]


def calibrate_stereo(left: Views, right: Views) -> StereoRig:
    """Calibrate a rig from detections in left / right image pairs (same order, same count).

    The rig's ``info`` holds ``rms_left``, ``rms_right``, ``per_view_rms`` ({left name: [left px, right
    px]}), ``rejected`` (views dropped as outliers and why) and ``not_found``.
    """
    if len(left.paths) != len(right.paths):
        raise InputError(
            f"--left, --right: {len(left.paths)} left images but {len(right.paths)} right images"
        )
    if left.image_size != right.image_size:
        raise InputError(f"--right: images are {right.image_size}, left images are {left.image_size}")
    mono_left, mono_right = calibrate_camera(left, "left"), calibrate_camera(right, "right")
    # Views are named by their left image; a pair goes when either of its images is an outlier.
    right_to_left = {r.name: lp.name for r, lp in zip(right.paths, left.paths, strict=True)}
    rejected: dict[str, str] = {}
    for side, mono, names in (("left", mono_left, None), ("right", mono_right, right_to_left)):
        for name, error in mono.rejected.items():
            key = names[name] if names else name
            rejected[key] = "; ".join(filter(None, [rejected.get(key), f"{side} view RMS {error:.2f} px"]))
    pairs = [
        i
        for i, (a, b) in enumerate(zip(left.detections, right.detections, strict=True))
        if a is not None and b is not None and left.paths[i].name not in rejected
    ]
    not_found = [
        left.paths[i].name
        for i, (a, b) in enumerate(zip(left.detections, right.detections, strict=True))
        if a is None or b is None
    ]
    data = [_common(left.detections[i], right.detections[i]) for i in pairs]
    usable = [k for k, d in enumerate(data) if len(d[0]) >= 6]
    pairs, data = [pairs[k] for k in usable], [data[k] for k in usable]
    _need_views(len(pairs), "stereo pairs")

    def fit(subset):
        flags = cv2.CALIB_USE_INTRINSIC_GUESS
        criteria = (cv2.TERM_CRITERIA_COUNT + cv2.TERM_CRITERIA_EPS, 100, 1e-6)
        result = cv2.stereoCalibrateExtended(
            [data[k][0] for k in subset],
            [data[k][1] for k in subset],
            [data[k][2] for k in subset],
            mono_left.camera.K.copy(),
            mono_left.camera.dist.copy(),
            mono_right.camera.K.copy(),
            mono_right.camera.dist.copy(),
            left.image_size,
            np.eye(3),
            np.zeros((3, 1)),
            flags=flags,
            criteria=criteria,
        )
        return result

    subset = list(range(len(pairs)))
    rms, K1, D1, K2, D2, R, T, _, _, _, _, errors = fit(subset)
    errors = np.asarray(errors).reshape(-1, 2)
    while len(subset) > MIN_VIEWS:
        worst = int(np.argmax(errors.max(axis=1)))
        if not _outliers(errors.max(axis=1))[worst]:
            break
        rejected[left.paths[pairs[subset[worst]]].name] = f"stereo view RMS {errors[worst].max():.2f} px"
        del subset[worst]
        rms, K1, D1, K2, D2, R, T, _, _, _, _, errors = fit(subset)
        errors = np.asarray(errors).reshape(-1, 2)
    info = {
        "rms_left": mono_left.rms,
        "rms_right": mono_right.rms,
        "views": len(subset),
        "per_view_rms": {
            left.paths[pairs[k]].name: [float(e) for e in err] for k, err in zip(subset, errors, strict=True)
        },
        "rejected": rejected,
        "not_found": not_found,
    }
    camera1 = Camera(K1, D1.reshape(-1), left.image_size, "left")
    camera2 = Camera(K2, D2.reshape(-1), right.image_size, "right")
    return StereoRig(camera1, camera2, R, T.reshape(3), float(rms), info)
