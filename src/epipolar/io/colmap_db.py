"""COLMAP database I/O: write cameras, images, keypoints, matches and verified two-view geometries
that COLMAP's mapper reconstructs from, and read a pair's matches back.

The file is SQLite with COLMAP's schema (colmap/scene/database.cc, COLMAP 4: one trivial rig per
camera and one frame per image beside the classic tables). Arrays are little-endian blobs:
keypoints float32 (N, 2), matches uint32 (M, 2), F / E / H float64 3x3 row-major, camera params
float64. ``pair_id = image_id1 * 2147483647 + image_id2`` with ``image_id1 < image_id2``.

COLMAP puts the centre of the top-left pixel at (0.5, 0.5), OpenCV at (0, 0): every coordinate
crosses that boundary through ``to_colmap_pixels`` / ``from_colmap_pixels`` and nowhere else.
"""

from __future__ import annotations

import sqlite3
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from epipolar.camera import Camera
from epipolar.errors import InputError
from epipolar.io.colmap_pixels import from_colmap_pixels, to_colmap_pixels
from epipolar.results import Matches

#: COLMAP's largest image id + 1, the multiplier of its pair ids.
MAX_IMAGE_ID = 2147483647
#: COLMAP's TwoViewGeometry::ConfigurationType for each of our configuration labels.
CONFIG_IDS = {
    "degenerate": 1,
    "calibrated": 2,
    "uncalibrated": 3,
    "planar": 4,
    "panoramic": 5,
    "planar_or_panoramic": 6,
    "watermark": 7,
}
#: COLMAP camera model ids (colmap/sensor/models.h).
PINHOLE, SIMPLE_RADIAL, OPENCV, FULL_OPENCV = 1, 2, 4, 6
_SENSOR_CAMERA = 0  # colmap::SensorType::CAMERA

_SCHEMA = (
    "CREATE TABLE IF NOT EXISTS rigs (rig_id INTEGER PRIMARY KEY AUTOINCREMENT NOT NULL, "
    "ref_sensor_id INTEGER NOT NULL, ref_sensor_type INTEGER NOT NULL)",
    "CREATE UNIQUE INDEX IF NOT EXISTS rig_ref_sensor_assignment ON rigs(ref_sensor_id, ref_sensor_type)",
    "CREATE TABLE IF NOT EXISTS rig_sensors (rig_id INTEGER NOT NULL, sensor_id INTEGER NOT NULL, "
    "sensor_type INTEGER NOT NULL, sensor_from_rig BLOB, "
    "FOREIGN KEY(rig_id) REFERENCES rigs(rig_id) ON DELETE CASCADE)",
    "CREATE TABLE IF NOT EXISTS cameras (camera_id INTEGER PRIMARY KEY AUTOINCREMENT NOT NULL, "
    "model INTEGER NOT NULL, width INTEGER NOT NULL, height INTEGER NOT NULL, params BLOB, "
    "prior_focal_length INTEGER NOT NULL)",
    "CREATE TABLE IF NOT EXISTS frames (frame_id INTEGER PRIMARY KEY AUTOINCREMENT NOT NULL, "
    "rig_id INTEGER NOT NULL, FOREIGN KEY(rig_id) REFERENCES rigs(rig_id) ON DELETE CASCADE)",
    "CREATE TABLE IF NOT EXISTS frame_data (frame_id INTEGER NOT NULL, data_id INTEGER NOT NULL, "
    "sensor_id INTEGER NOT NULL, sensor_type INTEGER NOT NULL, "
    "FOREIGN KEY(frame_id) REFERENCES frames(frame_id) ON DELETE CASCADE)",
    "CREATE TABLE IF NOT EXISTS images (image_id INTEGER PRIMARY KEY AUTOINCREMENT NOT NULL, "
    "name TEXT NOT NULL UNIQUE, camera_id INTEGER NOT NULL, "
    "CONSTRAINT image_id_check CHECK(image_id >= 0 and image_id < 2147483647), "
    "FOREIGN KEY(camera_id) REFERENCES cameras(camera_id))",
    "CREATE TABLE IF NOT EXISTS keypoints (image_id INTEGER PRIMARY KEY NOT NULL, rows INTEGER NOT NULL, "
    "cols INTEGER NOT NULL, data BLOB, FOREIGN KEY(image_id) REFERENCES images(image_id) ON DELETE CASCADE)",
    "CREATE TABLE IF NOT EXISTS matches (pair_id INTEGER PRIMARY KEY NOT NULL, rows INTEGER NOT NULL, "
    "cols INTEGER NOT NULL, data BLOB)",
    "CREATE TABLE IF NOT EXISTS two_view_geometries (pair_id INTEGER PRIMARY KEY NOT NULL, "
    "rows INTEGER NOT NULL, cols INTEGER NOT NULL, data BLOB, config INTEGER NOT NULL, "
    "F BLOB, E BLOB, H BLOB, qvec BLOB, tvec BLOB)",
)


def pair_id(image_id1: int, image_id2: int) -> int:
    """COLMAP's pair id of two image ids (order-free: the smaller id comes first)."""
    a, b = sorted((int(image_id1), int(image_id2)))
    return a * MAX_IMAGE_ID + b


@dataclass(frozen=True, eq=False)
class PairGeometry:
    """One image pair for the database.

    Attributes:
        name1, name2: image names (as in ``ImageEntry``).
        matches: (M, 2) int keypoint indices (image 1, image 2) of the putative matches.
        inliers: (K, 2) int keypoint indices of the verified matches (empty: not verified).
        configuration: our configuration label (``CONFIG_IDS``; others are written as degenerate).
        F, E, H: (3, 3) or None; R, t: ``cam2_from_cam1`` or None.
    """

    name1: str
    name2: str
    matches: np.ndarray
    inliers: np.ndarray
    configuration: str
    F: np.ndarray | None = None
    E: np.ndarray | None = None
    H: np.ndarray | None = None
    R: np.ndarray | None = None
    t: np.ndarray | None = None


def camera_params(camera: Camera | None, size: tuple[int, int]) -> tuple[int, np.ndarray, bool]:
    """COLMAP ``(model id, params, prior_focal_length)`` of a camera (None: uncalibrated).

    Without a camera: SIMPLE_RADIAL with COLMAP's own initial guess (focal 1.2 x the longer side,
    principal point at the image centre) and no prior, so the mapper refines it.
    """
    width, height = size
    if camera is None:
        return SIMPLE_RADIAL, np.array([1.2 * max(width, height), width / 2, height / 2, 0.0]), False
    K = np.asarray(camera.K)
    (cx, cy), (fx, fy) = to_colmap_pixels(K[:2, 2]), (K[0, 0], K[1, 1])
    dist = np.zeros(8)
    dist[: len(camera.dist)] = np.asarray(camera.dist)[:8]
    if not np.any(dist):
        return PINHOLE, np.array([fx, fy, cx, cy]), True
    if not np.any(dist[4:]):  # k1 k2 p1 p2
        return OPENCV, np.array([fx, fy, cx, cy, *dist[:4]]), True
    return FULL_OPENCV, np.array([fx, fy, cx, cy, *dist]), True


def _blob(array: np.ndarray, dtype: str) -> bytes:
    return np.ascontiguousarray(array, dtype=np.dtype(dtype).newbyteorder("<")).tobytes()


def _quaternion(R: np.ndarray) -> np.ndarray:
    """(w, x, y, z) of a rotation matrix, w >= 0: the eigenvector of the largest eigenvalue of
    Bar-Itzhack's symmetric 4x4 matrix (J. Guidance 2000), stable for every rotation angle."""
    # The matrix is written for the transposed (frame) rotation; R.T gives the rotation's own q.
    (xx, xy, xz), (yx, yy, yz), (zx, zy, zz) = np.asarray(R, dtype=np.float64).T
    M = (
        np.array(
            [
                [xx - yy - zz, yx + xy, zx + xz, yz - zy],
                [yx + xy, yy - xx - zz, zy + yz, zx - xz],
                [zx + xz, zy + yz, zz - xx - yy, xy - yx],
                [yz - zy, zx - xz, xy - yx, xx + yy + zz],
            ]
        )
        / 3.0
    )
    _, vectors = np.linalg.eigh(M)
    x, y, z, w = vectors[:, -1]
    q = np.array([w, x, y, z])
    return q if w >= 0 else -q


@dataclass(frozen=True, eq=False)
class ImageEntry:
    """One image for the database: its name, size (width, height), camera and keypoints.

    ``keypoints`` are (N, 2) OpenCV pixels of the image as given (shifted on writing).
    """

    name: str
    size: tuple[int, int]
    camera: Camera | None
    keypoints: np.ndarray


def write_database(path: str | Path, images: list[ImageEntry], pairs: list[PairGeometry]) -> Path:
    """Write a new COLMAP database (an existing file is refused) and return its path.

    Images get ids 1..N in the given order; equal cameras share one COLMAP camera (and rig). Each
    pair writes its putative matches, and its verified ones to ``two_view_geometries`` with the
    configuration, F / E / H and the pose (``qvec``, ``tvec`` of ``cam2_from_cam1``).
    """
    target = Path(path)
    if target.exists():
        raise InputError(f"--colmap: {target} exists; COLMAP databases are written new, remove it first")
    try:
        connection = sqlite3.connect(target)
    except sqlite3.Error as exc:
        raise InputError(f"--colmap: cannot create {target}: {exc}") from None
    with connection:
        for statement in _SCHEMA:
            connection.execute(statement)
        ids = _write_images(connection, images)
        for pair in pairs:
            _write_pair(connection, pair, ids)
    connection.close()
    return target


def _write_images(connection: sqlite3.Connection, images: list[ImageEntry]) -> dict[str, int]:
    cameras: dict[tuple, int] = {}
    ids: dict[str, int] = {}
    for image_id, entry in enumerate(images, start=1):
        model, params, prior = camera_params(entry.camera, entry.size)
        key = (model, *entry.size, *np.round(params, 9))
        if key not in cameras:
            cursor = connection.execute(
                "INSERT INTO cameras (model, width, height, params, prior_focal_length) "
                "VALUES (?, ?, ?, ?, ?)",
                (model, entry.size[0], entry.size[1], _blob(params, "f8"), int(prior)),
            )
            cameras[key] = int(cursor.lastrowid)
            connection.execute(
                "INSERT INTO rigs (rig_id, ref_sensor_id, ref_sensor_type) VALUES (?, ?, ?)",
                (cameras[key], cameras[key], _SENSOR_CAMERA),
            )
        camera_id = cameras[key]
        connection.execute(
            "INSERT INTO images (image_id, name, camera_id) VALUES (?, ?, ?)",
            (image_id, entry.name, camera_id),
        )
        connection.execute("INSERT INTO frames (frame_id, rig_id) VALUES (?, ?)", (image_id, camera_id))
        connection.execute(
            "INSERT INTO frame_data (frame_id, data_id, sensor_id, sensor_type) VALUES (?, ?, ?, ?)",
            (image_id, image_id, camera_id, _SENSOR_CAMERA),
        )
        keypoints = to_colmap_pixels(np.asarray(entry.keypoints).reshape(-1, 2))
        connection.execute(
            "INSERT INTO keypoints (image_id, rows, cols, data) VALUES (?, ?, ?, ?)",
            (image_id, keypoints.shape[0], 2, _blob(keypoints, "f4")),
        )
        ids[entry.name] = image_id
    return ids


def _write_pair(connection: sqlite3.Connection, pair: PairGeometry, ids: dict[str, int]) -> None:
    for name in (pair.name1, pair.name2):
        if name not in ids:
            raise InputError(f"pairs: image {name!r} of pair {pair.name1} {pair.name2} is not in the images")
    id1, id2 = ids[pair.name1], ids[pair.name2]
    matches = np.asarray(pair.matches, dtype=np.int64).reshape(-1, 2)
    inliers = np.asarray(pair.inliers, dtype=np.int64).reshape(-1, 2)
    R, t = pair.R, pair.t
    if id1 > id2:  # COLMAP stores a pair once, smaller image id first: swap columns and invert the pose
        matches, inliers = matches[:, ::-1], inliers[:, ::-1]
        F = None if pair.F is None else np.asarray(pair.F).T
        E = None if pair.E is None else np.asarray(pair.E).T
        H = None if pair.H is None else np.linalg.inv(pair.H)
        if R is not None and t is not None:
            R, t = np.asarray(R).T, -np.asarray(R).T @ np.asarray(t)
    else:
        F, E, H = pair.F, pair.E, pair.H
    key = pair_id(id1, id2)
    connection.execute(
        "INSERT INTO matches (pair_id, rows, cols, data) VALUES (?, ?, ?, ?)",
        (key, matches.shape[0], 2, _blob(matches, "u4")),
    )
    if inliers.shape[0] == 0:
        return
    eye = np.eye(3)
    connection.execute(
        "INSERT INTO two_view_geometries (pair_id, rows, cols, data, config, F, E, H, qvec, tvec) "
        "VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?, ?)",
        (
            key,
            inliers.shape[0],
            2,
            _blob(inliers, "u4"),
            CONFIG_IDS.get(pair.configuration, CONFIG_IDS["degenerate"]),
            _blob(eye * 0 if F is None else F, "f8"),
            _blob(eye * 0 if E is None else E, "f8"),
            _blob(eye if H is None else H, "f8"),
            _blob(np.array([1.0, 0, 0, 0]) if R is None else _quaternion(R), "f8"),
            _blob(np.zeros(3) if t is None else t, "f8"),
        ),
    )


def read_pair_matches(path: str | Path, name1: str, name2: str, verified: bool = True) -> Matches:
    """The matches of one pair from a COLMAP database, as OpenCV pixels of image 1 / image 2.

    Args:
        path: the database file.
        name1, name2: image names as stored in its ``images`` table, or paths ending in them
            (``analyze --matches-from`` passes the image paths as given).
        verified: take ``two_view_geometries`` (the verified inliers) when the pair has them, else
            the putative ``matches``.

    Returns:
        Matches with ``indices`` into each image's keypoints and ``matcher`` "colmap" or "colmap-verified".
    """
    source = Path(path)
    if not source.is_file():
        raise InputError(f"--matches-from: expected a COLMAP database file, got {source} (not found)")
    try:
        connection = sqlite3.connect(f"file:{source}?mode=ro", uri=True)
        with connection:
            return _read_pair(connection, source, name1, name2, verified)
    except sqlite3.DatabaseError as exc:
        raise InputError(f"--matches-from: {source} is not a COLMAP database ({exc})") from None


def _read_pair(connection, source: Path, name1: str, name2: str, verified: bool) -> Matches:
    ids = [_image_id(connection, source, name) for name in (name1, name2)]
    keypoints = [_keypoints(connection, image_id) for image_id in ids]
    key = pair_id(*ids)
    row, matcher = None, "colmap"
    if verified:
        row = connection.execute(
            "SELECT rows, data FROM two_view_geometries WHERE pair_id = ?", (key,)
        ).fetchone()
        matcher = "colmap-verified"
    if row is None or row[0] == 0:
        row, matcher = (
            connection.execute("SELECT rows, data FROM matches WHERE pair_id = ?", (key,)).fetchone(),
            "colmap",
        )
    if row is None or row[1] is None:
        raise InputError(f"--matches-from: {source} has no matches for {name1} {name2}")
    indices = np.frombuffer(row[1], dtype="<u4").reshape(-1, 2).astype(np.int64)
    if ids[0] > ids[1]:
        indices = indices[:, ::-1]
    if indices.size and (
        indices[:, 0].max() >= len(keypoints[0]) or indices[:, 1].max() >= len(keypoints[1])
    ):
        raise InputError(f"--matches-from: {source} has matches past the keypoints of {name1} {name2}")
    n = indices.shape[0]
    return Matches(
        pts1=keypoints[0][indices[:, 0]],
        pts2=keypoints[1][indices[:, 1]],
        indices=indices,
        distances=np.full(n, np.nan),
        ratios=np.full(n, np.nan),
        detector="colmap",
        matcher=matcher,
        counts={"matches": n},
    )


def _image_id(connection, source: Path, name: str) -> int:
    """The id of an image by its stored name: the longest trailing part of ``name`` (a path as given
    on the command line, e.g. ``frames/cam0/000.png``) that the ``images`` table holds."""
    parts = Path(name).parts
    for start in range(len(parts)):
        candidate = "/".join(parts[start:])
        row = connection.execute("SELECT image_id FROM images WHERE name = ?", (candidate,)).fetchone()
        if row is not None:
            return int(row[0])
    raise InputError(f"--matches-from: image {name!r} is not in {source}")


def _keypoints(connection, image_id: int) -> np.ndarray:
    row = connection.execute(
        "SELECT rows, cols, data FROM keypoints WHERE image_id = ?", (image_id,)
    ).fetchone()
    if row is None or row[2] is None:
        return np.zeros((0, 2))
    rows, cols = int(row[0]), int(row[1])
    data = np.frombuffer(row[2], dtype="<f4").reshape(rows, cols)
    return from_colmap_pixels(data[:, :2])
