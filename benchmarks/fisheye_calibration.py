"""Fisheye rig calibration on a simulated 960x600 rig with 11-17 px squares: corner window and lens model.

The rig of ``epipolar.bench.fisheye`` (known K, D, R, T; OpenCV's equidistant model) sees ``--views``
chessboard poses; the images go through the real detector. Rows, all on the same images in one run:

- the former fixed ``cornerSubPix`` window (``winSize`` 11, a 23 px window) = the anchor;
- ours (half-window 0.35 x the smallest square side, 2..11 px);

each calibrated with the pinhole model (``calibrateCamera`` / ``stereoCalibrate``) and the fisheye model
(``cv2.fisheye``). Columns: corner error against the exact projections (median, share > 1 px), views
kept / rejected, stereo RMS, largest relative error of fx, fy, cx, cy, largest fisheye radius error
``f * theta_d`` up to 60 deg (fisheye rows), |T| error, median |dy| of the corners after rectification.

    .venv/bin/python benchmarks/fisheye_calibration.py [--views 29] [--seed 5]
"""

from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import cv2
import numpy as np

from epipolar.bench import fisheye as fr
from epipolar.bench.stereo import rectified_corner_dy
from epipolar.errors import CalibrationError
from epipolar.stereo.board import Detection
from epipolar.stereo.calibrate import Views, calibrate_stereo, detect_board

_FLAGS = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
_SUBPIX = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_COUNT, 30, 1e-3)


def fixed_window(gray: np.ndarray) -> Detection | None:
    """The detection as it was: cornerSubPix with a fixed (11, 11) half-window."""
    found, corners = cv2.findChessboardCorners(gray, (fr.BOARD.cols, fr.BOARD.rows), flags=_FLAGS)
    if not found:
        return None
    corners = cv2.cornerSubPix(gray, corners, (11, 11), (-1, -1), _SUBPIX)
    ids = np.arange(fr.BOARD.cols * fr.BOARD.rows)
    return Detection(ids, fr.BOARD.object_points(), corners.reshape(-1, 2).astype(np.float32))


def render(folder: Path, views: int, seed: int):
    texture, to_texture = fr.chessboard_texture(fr.BOARD)
    poses = fr.board_poses(views, seed)
    images = {1: [], 2: []}
    for i, (R_board, t_board) in enumerate(poses):
        for side in (1, 2):
            image = fr.render_view(side, R_board, t_board, texture, to_texture)
            cv2.imwrite(str(folder / f"{'left' if side == 1 else 'right'}{i:02d}.png"), image)
            images[side].append(image)
    return poses, images


def corner_errors(detections, poses, side: int) -> np.ndarray:
    errors = [
        np.linalg.norm(d.image_points - fr.board_corners(side, *pose), axis=1)
        for d, pose in zip(detections, poses, strict=True)
        if d is not None
    ]
    return np.concatenate(errors) if errors else np.zeros(0)


def theta_d_error(K, D, K_true, D_true) -> float:
    theta = np.radians(np.linspace(0, 60, 200))
    powers = np.stack([theta**2, theta**4, theta**6, theta**8])
    radius = lambda K, D: K[0, 0] * theta * (1 + np.asarray(D) @ powers)  # noqa: E731
    return float(np.abs(radius(K, D) - radius(K_true, D_true)).max())


def row(name: str, model: str, detections, poses, folder: Path, views: int) -> str:
    errors = np.concatenate([corner_errors(detections[s], poses, s) for s in (1, 2)])
    names = {1: "left", 2: "right"}
    paths = {s: [folder / f"{names[s]}{i:02d}.png" for i in range(views)] for s in (1, 2)}
    left, right = (Views(paths[s], detections[s], fr.SIZE) for s in (1, 2))
    found = sum(a is not None and b is not None for a, b in zip(detections[1], detections[2], strict=True))
    head = f"| {name} | {model} | {np.median(errors):.3f} | {100 * np.mean(errors > 1):.1f} | "
    try:
        rig = calibrate_stereo(left, right, model)
    except CalibrationError as exc:
        return head + f"{found} | - | failed: {str(exc)[:60]}... | - | - | - | - |"
    truth = fr.RIG
    k_error = max(
        abs(K[i, j] - K_true[i, j]) / K_true[i, j]
        for K, K_true in ((rig.camera1.K, truth.K1), (rig.camera2.K, truth.K2))
        for i, j in ((0, 0), (1, 1), (0, 2), (1, 2))
    )
    radius = "-"
    if model == "fisheye":
        error1 = theta_d_error(rig.camera1.K, rig.camera1.dist, truth.K1, truth.D1)
        radius = f"{max(error1, theta_d_error(rig.camera2.K, rig.camera2.dist, truth.K2, truth.D2)):.2f}"
    t_error = np.linalg.norm(rig.T - truth.T) / np.linalg.norm(truth.T)
    dy = np.median(rectified_corner_dy(rig, left, right))
    return (
        head + f"{rig.info['views']} of {found} | {len(rig.info['rejected'])} | {rig.rms:.3f} | "
        f"{100 * k_error:.2f} | {radius} | {100 * t_error:.2f} | {dy:.3f} |"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--views", type=int, default=29)
    parser.add_argument("--seed", type=int, default=5)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        poses, images = render(folder, args.views, args.seed)
        print(
            "| corner window | model | corner error median (px) | corners > 1 px (%) | pairs kept | rejected "
            "| stereo RMS (px) | K error (%) | fisheye radius error (px) | T error (%) "
            "| rectified \\|dy\\| median (px) |"
        )
        print("|---|---|---|---|---|---|---|---|---|---|---|")
        ours = lambda gray: detect_board(gray, fr.BOARD)  # noqa: E731
        for name, detect in (("fixed 11 (anchor)", fixed_window), ("ours", ours)):
            detections = {s: [detect(image) for image in images[s]] for s in (1, 2)}
            for model in ("pinhole", "fisheye"):
                print(row(name, model, detections, poses, folder, args.views))


if __name__ == "__main__":
    main()
