"""Render image pairs of textured planes with exact ground-truth pose (ray casting in NumPy).

A few textured rectangles at different depths are seen by two pinhole cameras; each pixel shows the
nearest rectangle its ray hits. Textures are scikit-image's bundled sample images, so nothing is
downloaded.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from skimage import data

from epipolar.geometry import rotation_from_axis_angle


@dataclass(frozen=True)
class RenderedPair:
    image1: np.ndarray  # (H, W, 3) uint8 BGR
    image2: np.ndarray
    K: np.ndarray  # (3, 3), shared by both cameras
    R: np.ndarray  # cam2_from_cam1
    t: np.ndarray  # unit norm, cam2_from_cam1
    baseline: float


@dataclass(frozen=True)
class Plane:
    origin: np.ndarray  # (3,) a corner, camera-1 frame
    u: np.ndarray  # (3,) edge along the texture's x
    v: np.ndarray  # (3,) edge along the texture's y
    texture: np.ndarray  # (h, w, 3) uint8 BGR


def _texture(name: str) -> np.ndarray:
    image = getattr(data, name)()
    if image.ndim == 2:
        image = np.stack([image] * 3, axis=-1)
    return cv2.cvtColor(np.ascontiguousarray(image[..., :3]), cv2.COLOR_RGB2BGR)


def _render(
    planes: list[Plane], K: np.ndarray, R: np.ndarray, t: np.ndarray, size: tuple[int, int]
) -> np.ndarray:
    width, height = size
    xs, ys = np.meshgrid(np.arange(width, dtype=np.float64), np.arange(height, dtype=np.float64))
    pix = np.stack([xs.ravel(), ys.ravel(), np.ones(xs.size)], axis=1)
    centre = -R.T @ t
    directions = pix @ np.linalg.inv(K).T @ R  # rows: R^T K^-1 x
    best = np.full(xs.size, np.inf)
    out = np.full((xs.size, 3), 40, dtype=np.float32)
    for plane in planes:
        normal = np.cross(plane.u, plane.v)
        denom = directions @ normal
        with np.errstate(divide="ignore", invalid="ignore"):
            s = ((plane.origin - centre) @ normal) / denom
        hits = centre + directions * s[:, None]
        rel = hits - plane.origin
        a = rel @ plane.u / (plane.u @ plane.u)
        b = rel @ plane.v / (plane.v @ plane.v)
        visible = (s > 0) & (s < best) & (a >= 0) & (a <= 1) & (b >= 0) & (b <= 1)
        h, w = plane.texture.shape[:2]
        map_x = (a * (w - 1)).astype(np.float32).reshape(height, width)
        map_y = (b * (h - 1)).astype(np.float32).reshape(height, width)
        sampled = cv2.remap(plane.texture, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REFLECT)
        out[visible] = sampled.reshape(-1, 3)[visible]
        best = np.where(visible, s, best)
    return out.reshape(height, width, 3).astype(np.uint8)


def render_pair(
    rotation_deg: float = 4.0,
    baseline: float = 0.6,
    planar: bool = False,
    size: tuple[int, int] = (800, 600),
    seed: int = 0,
) -> RenderedPair:
    """Render a textured multi-plane scene (or a single plane) from two cameras.

    Camera 1 is at the origin looking down +z; camera 2 is rotated by ``rotation_deg`` about a
    seeded random axis and displaced by ``baseline`` mostly sideways.
    """
    rng = np.random.default_rng(seed)
    width, height = size
    K = np.array([[700.0, 0, width / 2 - 0.5], [0, 700.0, height / 2 - 0.5], [0, 0, 1]])
    wall = Plane(
        np.array([-7.0, -5.0, 9.0]), np.array([14.0, 0, 0]), np.array([0, 10.0, 0.5]), _texture("astronaut")
    )
    planes = [wall]
    if not planar:
        planes += [
            Plane(
                np.array([-2.6, -1.8, 4.0]),
                np.array([2.0, 0, -0.6]),
                np.array([0, 2.0, 0.2]),
                _texture("coffee"),
            ),
            Plane(
                np.array([0.8, -0.5, 5.2]),
                np.array([2.0, 0, 0.8]),
                np.array([0, 2.2, -0.3]),
                _texture("chelsea"),
            ),
            Plane(
                np.array([-1.0, 1.2, 3.2]),
                np.array([1.6, 0, 0.3]),
                np.array([0, 1.0, 0.9]),
                _texture("rocket"),
            ),
        ]
    axis = rng.normal(size=3)
    axis /= np.linalg.norm(axis)
    R = rotation_from_axis_angle(axis * np.deg2rad(rotation_deg))
    direction = np.array([1.0, 0.1 * rng.normal(), 0.3 * rng.normal()])
    direction /= np.linalg.norm(direction)
    # Camera 2's centre sits at baseline * direction in camera-1 frame: t = -R C2.
    t = -R @ (baseline * direction) if baseline > 0 else np.zeros(3)
    image1 = _render(planes, K, np.eye(3), np.zeros(3), size)
    image2 = _render(planes, K, R, t, size)
    t_unit = t / np.linalg.norm(t) if baseline > 0 else np.array([1.0, 0.0, 0.0])
    return RenderedPair(image1, image2, K, R, t_unit, baseline)
