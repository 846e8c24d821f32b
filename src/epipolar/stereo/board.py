"""Calibration targets and their detection: chessboard and ChArUco boards, corners in every image.

Chessboard corners come from ``findChessboardCorners`` and are refined by ``cornerSubPix`` with a
window that follows the board's square size in the image; ChArUco corners from
``cv2.aruco.CharucoDetector``, which refines its corners itself.
"""

from __future__ import annotations

import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from epipolar.errors import CalibrationError, InputError, OptionError
from epipolar.io.images import load_image, to_gray

_SUBPIX = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 30, 1e-3)
#: cornerSubPix half-window as a share of the smallest square side, and its bounds (px).
SUBPIX_SQUARE_SHARE = 0.35
SUBPIX_MIN, SUBPIX_MAX = 2, 11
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


def subpix_half_window(corners: np.ndarray, board: Board) -> int:
    """``cornerSubPix`` half-window (px) for chessboard corners (cols * rows, 2) found in one image.

    The refinement window must stay inside the four squares around a corner: a window wider than a
    square takes in the neighbouring corners and pulls the estimate off (OpenCV's fixed 11, a 23 px
    window, does this on boards with squares under ~20 px). Take SUBPIX_SQUARE_SHARE of the smallest
    square side measured between adjacent detected corners, clamped to [2, 11] px (11: OpenCV's
    sample value, enough for any square).
    """
    grid = corners.reshape(board.rows, board.cols, 2)
    along_rows = np.linalg.norm(np.diff(grid, axis=1), axis=2)
    along_cols = np.linalg.norm(np.diff(grid, axis=0), axis=2)
    side = float(min(along_rows.min(), along_cols.min()))
    return int(np.clip(np.floor(SUBPIX_SQUARE_SHARE * side), SUBPIX_MIN, SUBPIX_MAX))


def detect_board(gray: np.ndarray, board: Board) -> Detection | None:
    """Corners of ``board`` in a (H, W) uint8 image with sub-pixel refinement; None when not found.

    Chessboard corners are refined with a window that follows the squares' size in this image
    (:func:`subpix_half_window`)."""
    if board.kind == "chessboard":
        flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
        found, corners = cv2.findChessboardCorners(gray, (board.cols, board.rows), flags=flags)
        if not found:
            return None
        half = subpix_half_window(corners.reshape(-1, 2), board)
        corners = cv2.cornerSubPix(gray, corners, (half, half), (-1, -1), _SUBPIX)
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
