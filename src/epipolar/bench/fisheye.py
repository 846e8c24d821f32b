"""Chessboard views through a simulated fisheye stereo rig (OpenCV's equidistant model), ray cast in NumPy.

Used by the tests and ``benchmarks/fisheye_calibration.py``: a 960 x 600 rig with 11-17 px squares, the
case where a fixed ``cornerSubPix`` window fails.

Every pixel of a camera is sampled 2 x 2 times; each sample's ray comes from ``cv2.fisheye.undistortPoints``
(the exact inverse of ``cv2.fisheye.projectPoints`` with the rig's K, D), is intersected with the board
plane and reads a chessboard texture; the samples are averaged (area anti-aliasing) and blurred a little
like a real lens. Ground truth: K1, D1, K2, D2, R, T of :data:`RIG` and every board pose.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np

from epipolar.geometry import rotation_from_axis_angle
from epipolar.stereo.calibrate import Board

SIZE = (960, 600)
#: 9 x 6 inner corners of 25 mm: 11-17 px squares at 0.45-0.75 m with f = 330 px.
BOARD = Board(9, 6, 0.025)
SUPERSAMPLE = 2


@dataclass(frozen=True)
class FisheyeRig:
    K1: np.ndarray
    D1: np.ndarray
    K2: np.ndarray
    D2: np.ndarray
    R: np.ndarray  # cam2_from_cam1
    T: np.ndarray  # metres


RIG = FisheyeRig(
    K1=np.array([[331.0, 0.0, 481.5], [0.0, 330.0, 301.0], [0.0, 0.0, 1.0]]),
    D1=np.array([0.021, -0.012, 0.004, -0.0007]),
    K2=np.array([[328.5, 0.0, 476.0], [0.0, 328.0, 297.5], [0.0, 0.0, 1.0]]),
    D2=np.array([0.018, -0.009, 0.0025, -0.0004]),
    R=rotation_from_axis_angle(np.array([0.01, 0.03, -0.005])),
    T=np.array([-0.12, 0.0015, 0.002]),
)


def chessboard_texture(board: Board, px: int = 48) -> tuple[np.ndarray, np.ndarray]:
    """White-margined chessboard (uint8) and the 3x3 map from board coordinates (m) to texture pixels."""
    squares_x, squares_y = board.cols + 1, board.rows + 1
    texture = np.full(((squares_y + 2) * px, (squares_x + 2) * px), 255, np.uint8)
    for i in range(squares_x):
        for j in range(squares_y):
            if (i + j) % 2 == 0:
                texture[(j + 1) * px : (j + 2) * px, (i + 1) * px : (i + 2) * px] = 0
    # Board origin (first inner corner) is the pixel edge 2 * px: pixel-centre coordinate 2 * px - 0.5.
    scale = px / board.square
    return texture, np.array([[scale, 0, 2 * px - 0.5], [0, scale, 2 * px - 0.5], [0, 0, 1]])


@lru_cache(maxsize=4)
def _rays(side: int) -> np.ndarray:
    """(H*s, W*s, 3) unit-z rays of the sub-pixel samples of camera ``side`` (1 or 2)."""
    K, D = (RIG.K1, RIG.D1) if side == 1 else (RIG.K2, RIG.D2)
    w, h = SIZE
    s = SUPERSAMPLE
    xs = (np.arange(w * s) + 0.5) / s - 0.5
    ys = (np.arange(h * s) + 0.5) / s - 0.5
    grid = np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 1, 2)
    plane = cv2.fisheye.undistortPoints(grid, K, D.reshape(4, 1)).reshape(h * s, w * s, 2)
    return np.concatenate([plane, np.ones((h * s, w * s, 1))], axis=-1)


def render_view(side: int, R_board: np.ndarray, t_board: np.ndarray, texture, to_texture) -> np.ndarray:
    """(H, W) uint8 image of the board (pose ``X_cam1 = R_board @ P + t_board``) seen by camera ``side``."""
    if side == 2:
        R_board, t_board = RIG.R @ R_board, RIG.R @ t_board + RIG.T
    rays = _rays(side) @ R_board  # board-frame directions R^T d, row-wise
    origin = -R_board.T @ t_board
    with np.errstate(divide="ignore", invalid="ignore"):
        s = -origin[2] / rays[..., 2]
    u = origin[0] + s * rays[..., 0]
    v = origin[1] + s * rays[..., 1]
    tx = to_texture[0, 0] * u + to_texture[0, 2]
    ty = to_texture[1, 1] * v + to_texture[1, 2]
    behind = ~(s > 0)
    tx[behind], ty[behind] = -1e6, -1e6
    big = cv2.remap(texture, tx.astype(np.float32), ty.astype(np.float32), cv2.INTER_LINEAR, borderValue=150)
    image = cv2.resize(big, SIZE, interpolation=cv2.INTER_AREA)
    return cv2.GaussianBlur(image, (0, 0), 0.5)


def board_poses(count: int, seed: int):
    """Board poses (R_board, t_board) in camera 1 spread over the field of view, 0.45-0.75 m away."""
    rng = np.random.default_rng(seed)
    centre = np.array([4 * BOARD.square, 2.5 * BOARD.square, 0.0])
    poses = []
    while len(poses) < count:
        off_axis = np.radians(rng.uniform(0, 50))
        azimuth = rng.uniform(0, 2 * np.pi)
        direction = np.array(
            [np.sin(off_axis) * np.cos(azimuth), np.sin(off_axis) * np.sin(azimuth), np.cos(off_axis)]
        )
        distance = rng.uniform(0.45, 0.75)
        # Face the camera, then tilt by up to 35 degrees about a random in-plane axis.
        facing = _rotation_to(np.array([0.0, 0.0, 1.0]), direction)
        axis = rng.normal(size=3)
        axis[2] = 0.3 * axis[2]
        tilt = rotation_from_axis_angle(axis / np.linalg.norm(axis) * np.radians(rng.uniform(5, 35)))
        R_board = facing @ tilt
        t_board = distance * direction - R_board @ centre
        poses.append((R_board, t_board))
    return poses


def _rotation_to(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    axis = np.cross(a, b)
    norm = np.linalg.norm(axis)
    if norm < 1e-12:
        return np.eye(3)
    return rotation_from_axis_angle(axis / norm * np.arccos(np.clip(a @ b, -1, 1)))


def board_corners(side: int, R_board: np.ndarray, t_board: np.ndarray) -> np.ndarray:
    """(cols * rows, 2) exact fisheye projections of the board's inner corners in camera ``side``."""
    if side == 2:
        R_board, t_board = RIG.R @ R_board, RIG.R @ t_board + RIG.T
    K, D = (RIG.K1, RIG.D1) if side == 1 else (RIG.K2, RIG.D2)
    obj = BOARD.object_points().astype(np.float64).reshape(-1, 1, 3)
    pts, _ = cv2.fisheye.projectPoints(
        obj, cv2.Rodrigues(R_board)[0], t_board.reshape(3, 1), K, D.reshape(4, 1)
    )
    return pts.reshape(-1, 2)
