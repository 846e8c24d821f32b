"""The unbroken inputs the fuzzer mutates: real image pairs, chessboard views and calibration files."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np


def write_seed_inputs(folder: Path) -> dict[str, Path]:
    """Write the unbroken inputs the mutations start from; returns name -> path.

    Images: a 400x300 crop of scikit-image's astronaut and the same scene seen after a small rotation
    and shift (a real pair with matches), as PNG and JPEG. Calibration: one K in OpenCV YAML, JSON and
    ROS camera_info form, all valid for these images.
    """
    from skimage import data

    folder.mkdir(parents=True, exist_ok=True)
    rgb = data.astronaut()[40:340, 60:460]
    image1 = np.ascontiguousarray(rgb[:, :, ::-1])
    warp = cv2.getRotationMatrix2D((200.0, 150.0), 4.0, 1.02)
    warp[:, 2] += (9.0, -5.0)
    image2 = cv2.warpAffine(image1, warp, (400, 300), borderMode=cv2.BORDER_REFLECT)
    paths = {
        "image1.png": image1,
        "image2.png": image2,
        "image1.jpg": image1,
        "image2.jpg": image2,
    }
    out: dict[str, Path] = {}
    for name, image in paths.items():
        path = folder / name
        cv2.imwrite(str(path), image)
        out[name] = path
    fx, cx, cy = 420.0, 199.5, 149.5
    (folder / "camera.yaml").write_text(
        "%YAML:1.0\n---\nimage_width: 400\nimage_height: 300\n"
        "camera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n"
        f"   data: [ {fx}, 0., {cx}, 0., {fx}, {cy}, 0., 0., 1. ]\n"
        "distortion_coefficients: !!opencv-matrix\n   rows: 1\n   cols: 5\n   dt: d\n"
        "   data: [ 0., 0., 0., 0., 0. ]\n"
    )
    (folder / "camera.json").write_text(
        json.dumps(
            {"K": [[fx, 0, cx], [0, fx, cy], [0, 0, 1]], "dist": [0, 0, 0, 0, 0], "image_size": [400, 300]}
        )
    )
    (folder / "camera_info.yaml").write_text(
        "image_width: 400\nimage_height: 300\ncamera_name: fuzz\n"
        "camera_matrix:\n  rows: 3\n  cols: 3\n"
        f"  data: [{fx}, 0, {cx}, 0, {fx}, {cy}, 0, 0, 1]\n"
        "distortion_model: plumb_bob\n"
        "distortion_coefficients:\n  rows: 1\n  cols: 5\n  data: [0, 0, 0, 0, 0]\n"
    )
    for name in ("camera.yaml", "camera.json", "camera_info.yaml"):
        out[name] = folder / name
    out.update(_write_stereo_seeds(folder, image1))
    out.update(_write_chessboard_seeds(folder))
    return out


def _write_stereo_seeds(folder: Path, image: np.ndarray) -> dict[str, Path]:
    """A rectified pair (the right view is the left shifted by 12 px) and its Middlebury calib.txt."""
    left = image
    right = np.ascontiguousarray(np.roll(image, -12, axis=1))
    cv2.imwrite(str(folder / "left.png"), left)
    cv2.imwrite(str(folder / "right.png"), right)
    (folder / "calib.txt").write_text(
        "cam0=[420 0 199.5; 0 420 149.5; 0 0 1]\ncam1=[420 0 199.5; 0 420 149.5; 0 0 1]\n"
        "doffs=0\nbaseline=100\nwidth=400\nheight=300\nndisp=32\nisint=0\nvmin=8\nvmax=16\n"
    )
    return {name: folder / name for name in ("left.png", "right.png", "calib.txt")}


def _write_chessboard_seeds(folder: Path) -> dict[str, Path]:
    """Four views of a 10x7-square chessboard (9x6 inner corners) under different homographies."""
    square = 24
    board = np.kron(
        (np.indices((7, 10)).sum(axis=0) % 2).astype(np.uint8), np.ones((square, square), np.uint8)
    )
    board = cv2.copyMakeBorder(board * 255, square, square, square, square, cv2.BORDER_CONSTANT, value=255)
    h, w = board.shape
    corners = np.float32([[0, 0], [w, 0], [w, h], [0, h]])
    views = {
        "board0.png": [[60, 40], [340, 55], [330, 260], [70, 250]],
        "board1.png": [[40, 70], [300, 30], [350, 240], [50, 270]],
        "board2.png": [[90, 30], [360, 80], [310, 280], [40, 230]],
        "board3.png": [[50, 50], [330, 40], [360, 250], [80, 270]],
    }
    out = {}
    for name, quad in views.items():
        H = cv2.getPerspectiveTransform(corners, np.float32(quad))
        view = cv2.warpPerspective(board, H, (400, 300), flags=cv2.INTER_AREA, borderValue=128)
        cv2.imwrite(str(folder / name), view)
        out[name] = folder / name
    return out
