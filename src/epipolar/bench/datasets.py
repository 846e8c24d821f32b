"""Readers for the ground-truth formats of the real test data (see ../shared/data/README.md).

The data itself is research-only and never part of the package: callers pass the folder.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from epipolar.camera import Camera
from epipolar.errors import CalibrationError
from epipolar.io.images import read_image_size


@dataclass(frozen=True)
class PosedImage:
    """One image with its camera and world pose.

    Attributes:
        path: the image file.
        camera: its intrinsics (and size).
        cam_from_world_R: (3, 3); cam_from_world_t: (3,), so ``X_cam = R X_world + t``.
    """

    path: Path
    camera: Camera
    cam_from_world_R: np.ndarray
    cam_from_world_t: np.ndarray


def relative_pose(a: PosedImage, b: PosedImage) -> tuple[np.ndarray, np.ndarray]:
    """Ground-truth ``cam2_from_cam1`` from image ``a`` (camera 1) to ``b`` (camera 2); t in world units."""
    R = b.cam_from_world_R @ a.cam_from_world_R.T
    t = b.cam_from_world_t - R @ a.cam_from_world_t
    return R, t


def read_strecha_camera(path: Path) -> tuple[Camera, np.ndarray, np.ndarray]:
    """Read a Strecha ``.camera`` file.

    Format (9 lines): K (3 rows), distortion (3 numbers, zero here), R = camera-to-world rotation
    (3 rows), C = camera centre in world, ``width height``. World to camera: ``x = R^T (X - C)``.

    Returns:
        (camera, cam_from_world_R, cam_from_world_t).
    """
    try:
        rows = [
            [float(v) for v in line.split()] for line in Path(path).read_text().splitlines() if line.strip()
        ]
        K = np.array(rows[0:3])
        R_c2w = np.array(rows[4:7])
        C = np.array(rows[7])
        width, height = (int(v) for v in rows[8])
    except (OSError, ValueError, IndexError) as exc:
        raise CalibrationError(f"{path}: not a Strecha .camera file ({exc})") from None
    camera = Camera(K=K, image_size=(width, height), name=Path(path).name)
    R = R_c2w.T
    return camera, R, -R @ C


def strecha_images(root: Path) -> list[PosedImage]:
    """All images of a Strecha scene folder (``images/NNNN.jpg`` + ``gt_dense_cameras``)."""
    root = Path(root)
    out = []
    for image in sorted((root / "images").glob("*.jpg")):
        camera, R, t = read_strecha_camera(root / "gt_dense_cameras" / f"{image.name}.camera")
        out.append(PosedImage(image, camera, R, t))
    return out


@dataclass(frozen=True)
class PosePair:
    """An image pair with ground-truth relative pose.

    Attributes:
        name: "image1 image2" key.
        image1, image2: image files.
        camera1, camera2: their cameras.
        R, t: ground truth ``cam2_from_cam1`` (t in the data set's units, not normalized).
    """

    name: str
    image1: Path
    image2: Path
    camera1: Camera
    camera2: Camera
    R: np.ndarray
    t: np.ndarray


def _pair(a: PosedImage, b: PosedImage) -> PosePair:
    R, t = relative_pose(a, b)
    return PosePair(f"{a.path.name} {b.path.name}", a.path, b.path, a.camera, b.camera, R, t)


def strecha_pairs(root: Path, max_gap: int = 4) -> list[PosePair]:
    """Pairs (i, i + g) for g = 1..max_gap of a Strecha scene (fountain-P11: 34 pairs for gaps 1-4)."""
    images = strecha_images(root)
    return [_pair(images[i], images[i + g]) for g in range(1, max_gap + 1) for i in range(len(images) - g)]


def kitti_images(root: Path) -> list[PosedImage]:
    """KITTI odometry frames with poses.

    ``calib.txt``: rows of 12 numbers (optionally prefixed "P0:"), ``K = P0[:, :3]``; ``poses.txt``: one
    row-major 3x4 camera-to-world ``[R|t]`` per frame; images in ``image_l/`` (or ``image_0/``).
    """
    root = Path(root)
    try:
        first = (root / "calib.txt").read_text().splitlines()[0].split()
        P0 = np.array([float(v) for v in first[-12:]]).reshape(3, 4)
        rows = [r for r in (root / "poses.txt").read_text().splitlines() if r.strip()]
        c2w = [np.array([float(v) for v in r.split()]).reshape(3, 4) for r in rows]
    except (OSError, ValueError, IndexError) as exc:
        raise CalibrationError(f"{root}: not a KITTI odometry folder ({exc})") from None
    folder = root / "image_l" if (root / "image_l").is_dir() else root / "image_0"
    paths = sorted(folder.glob("*.png"))
    if len(paths) != len(c2w):
        raise CalibrationError(f"{root}: {len(paths)} images but {len(c2w)} poses")
    out = []
    for path, pose in zip(paths, c2w, strict=True):
        R = pose[:, :3].T
        size = read_image_size(path)
        out.append(PosedImage(path, Camera(K=P0[:, :3], image_size=size, name="kitti"), R, -R @ pose[:, 3]))
    return out


def kitti_pairs(root: Path, step: int = 5, gaps: tuple[int, ...] = (1, 3, 5, 8)) -> list[PosePair]:
    """Every ``step``-th frame paired with the frames ``gaps`` later (sequence 1: 39 pairs)."""
    images = kitti_images(root)
    return [
        _pair(images[i], images[i + g])
        for i in range(0, len(images), step)
        for g in gaps
        if i + g < len(images)
    ]


def scannet_pairs(root: Path) -> list[PosePair]:
    """SuperGlue's ScanNet sample.

    ``pairs_with_gt.txt`` rows: ``name0 name1 rot0 rot1 K0(9) K1(9) T_0to1(16)``, row-major;
    ``X1 = R X0 + t``.
    """
    root = Path(root)
    out = []
    for line in (root / "pairs_with_gt.txt").read_text().splitlines():
        parts = line.split()
        if not parts:
            continue
        try:
            values = np.array([float(v) for v in parts[4:]])
            K0, K1, T = values[:9].reshape(3, 3), values[9:18].reshape(3, 3), values[18:34].reshape(4, 4)
        except ValueError as exc:
            raise CalibrationError(f"{root / 'pairs_with_gt.txt'}: malformed row ({exc})") from None
        p0, p1 = root / "images" / parts[0], root / "images" / parts[1]
        cam0 = Camera(K=K0, image_size=read_image_size(p0), name=parts[0])
        cam1 = Camera(K=K1, image_size=read_image_size(p1), name=parts[1])
        out.append(PosePair(f"{parts[0]} {parts[1]}", p0, p1, cam0, cam1, T[:3, :3], T[:3, 3]))
    return out


#: AdelaideRMF scenes by kind (../shared/data/README.md): several rigid motions (one F each), one
#: motion, and one rigid scene of several planes (one H each).
ADELAIDE_MULTI_MOTION = (
    "biscuitbook",
    "breadcube",
    "cubetoy",
    "dinobooks",
    "breadtoycar",
    "boardgame",
    "gamebiscuit",
)
ADELAIDE_SINGLE_MOTION = ("biscuit", "game")
ADELAIDE_MULTI_PLANE = ("barrsmith", "bonhall", "elderhalla", "library", "napiera")


@dataclass(frozen=True)
class LabelledScene:
    """One AdelaideRMF scene: images and hand-labelled correspondences.

    Attributes:
        name: the scene (file stem).
        image1, image2: (H, W, 3) uint8 BGR images.
        pts1, pts2: (N, 2) float64 pixels of the correspondences.
        labels: (N,) int, 0 for a gross outlier, k >= 1 for structure k.
    """

    name: str
    image1: np.ndarray
    image2: np.ndarray
    pts1: np.ndarray
    pts2: np.ndarray
    labels: np.ndarray


def adelaide_scene(root: Path, name: str) -> LabelledScene:
    """Read ``root / f"{name}.mat"`` (Wong et al. 2011).

    The file holds ``data`` 6xN ``(x1, y1, 1, x2, y2, 1)``, ``label`` and RGB images ``img1``, ``img2``.
    """
    import scipy.io

    z = scipy.io.loadmat(str(Path(root) / f"{name}.mat"))
    data = np.asarray(z["data"], dtype=np.float64)
    bgr = [np.ascontiguousarray(np.asarray(z[k])[..., ::-1]) for k in ("img1", "img2")]
    return LabelledScene(
        name, bgr[0], bgr[1], data[:2].T.copy(), data[3:5].T.copy(), z["label"].ravel().astype(int)
    )
