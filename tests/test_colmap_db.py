"""COLMAP database export and reading: the half-pixel boundary, the schema read back by pycolmap, and
a KITTI stretch through `batch --colmap` that COLMAP's incremental mapper reconstructs."""

from __future__ import annotations

import json
import shutil
import sqlite3
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import epipolar
from epipolar.errors import InputError
from epipolar.geometry import rotation_error_deg, translation_error_deg
from epipolar.io.colmap_db import (
    MAX_IMAGE_ID,
    ImageEntry,
    PairGeometry,
    _quaternion,
    camera_params,
    from_colmap_pixels,
    pair_id,
    read_pair_matches,
    to_colmap_pixels,
    write_database,
)
from epipolar.synthetic import make_scene

EPIPOLAR = shutil.which("epipolar", path=str(Path(sys.executable).parent)) or "epipolar"


def test_half_pixel_convention_and_pair_ids():
    pts = np.array([[0.0, 0.0], [10.25, 3.5]])
    assert np.array_equal(to_colmap_pixels(pts), [[0.5, 0.5], [10.75, 4.0]])
    assert np.array_equal(from_colmap_pixels(to_colmap_pixels(pts)), pts)
    assert pair_id(3, 7) == pair_id(7, 3) == 3 * MAX_IMAGE_ID + 7
    model, params, prior = camera_params(
        epipolar.Camera(np.array([[500.0, 0, 319.5], [0, 510, 239.5], [0, 0, 1]])), (640, 480)
    )
    assert model == 1 and np.array_equal(params, [500, 510, 320, 240]) and prior
    model, params, prior = camera_params(None, (640, 480))
    assert model == 2 and params[0] == 1.2 * 640 and not prior


def test_quaternion_matches_the_rotation():
    for seed in range(20):
        R = epipolar.geometry.rotation_from_axis_angle(np.random.default_rng(seed).normal(size=3) * 1.5)
        w, x, y, z = _quaternion(R)
        back = np.array(
            [
                [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
            ]
        )
        assert w >= 0 and np.abs(back - R).max() < 1e-12


def _synthetic_database(tmp_path, swap: bool = False):
    scene = make_scene(0, n_points=120, noise_px=0.0)
    camera = epipolar.Camera(scene.K1)
    kp1, kp2 = scene.pts1[::-1].copy(), scene.pts2.copy()  # keypoint i of image 1 is match n-1-i
    n = len(scene.pts1)
    matches = np.stack([np.arange(n)[::-1], np.arange(n)], axis=1)
    images = [
        ImageEntry("a.png", scene.image_size, camera, kp1),
        ImageEntry("b.png", scene.image_size, camera, kp2),
    ]
    pair = PairGeometry(
        "a.png", "b.png", matches, matches[:100], "calibrated", F=scene.F, E=scene.E, R=scene.R, t=scene.t
    )
    if swap:
        images = images[::-1]
    db = write_database(tmp_path / "db.db", images, [pair])
    return scene, db, matches


@pytest.mark.parametrize("swap", [False, True])
def test_round_trip_through_our_reader(tmp_path, swap):
    scene, db, _ = _synthetic_database(tmp_path, swap)
    verified = read_pair_matches(db, "a.png", "b.png")
    assert verified.matcher == "colmap-verified" and len(verified) == 100
    # float32 blobs: ~1e-4 px at 1000 px.
    assert np.abs(verified.pts1 - scene.pts1[:100]).max() < 1e-3
    assert np.abs(verified.pts2 - scene.pts2[:100]).max() < 1e-3
    by_path = read_pair_matches(db, "/data/frames/a.png", "frames/b.png")
    assert np.array_equal(by_path.pts1, verified.pts1)
    putative = read_pair_matches(db, "a.png", "b.png", verified=False)
    assert len(putative) == 120
    backwards = read_pair_matches(db, "b.png", "a.png")
    assert np.array_equal(backwards.pts1, verified.pts2)
    with pytest.raises(InputError, match="'c.png' is not in"):
        read_pair_matches(db, "a.png", "c.png")
    with pytest.raises(InputError, match="exists"):
        _synthetic_database(tmp_path)
    (tmp_path / "junk.db").write_text("not sqlite" * 100)
    with pytest.raises(InputError, match="not a COLMAP database"):
        read_pair_matches(tmp_path / "junk.db", "a.png", "b.png")


@pytest.mark.parametrize("swap", [False, True])
def test_pycolmap_reads_what_we_wrote(tmp_path, swap):
    pycolmap = pytest.importorskip("pycolmap")
    scene, db, matches = _synthetic_database(tmp_path, swap)
    database = pycolmap.Database.open(str(db))
    try:
        images = {image.name: image for image in database.read_all_images()}
        a, b = images["a.png"].image_id, images["b.png"].image_id
        assert np.allclose(database.read_keypoints(a)[:, :2], scene.pts1[::-1] + 0.5, atol=1e-3)
        camera = database.read_camera(images["a.png"].camera_id)
        assert np.allclose(camera.params, [*np.diag(scene.K1)[:2], *(scene.K1[:2, 2] + 0.5)])
        geometry = database.read_two_view_geometry(a, b)
        assert int(geometry.config) == 2 and geometry.inlier_matches.shape == (100, 2)
        pose = geometry.cam2_from_cam1  # pycolmap inverts the stored pose when a > b: always a -> b
        R, t = pose.rotation.matrix(), pose.translation
        assert (
            rotation_error_deg(R, scene.R) < 1e-6
            and translation_error_deg(t, scene.t, up_to_sign=False) < 1e-6
        )
        kp_a = database.read_keypoints(a)[:, :2] - 0.5
        kp_b = database.read_keypoints(b)[:, :2] - 0.5
        inl = geometry.inlier_matches
        assert np.abs(kp_a[inl[:, 0]] - scene.pts1[:100]).max() < 1e-3
        assert np.abs(kp_b[inl[:, 1]] - scene.pts2[:100]).max() < 1e-3
    finally:
        database.close()


def _kitti(shared_data, count: int = 11):
    from epipolar.bench.datasets import kitti_images

    return kitti_images(shared_data / "pose" / "kitti_odometry_seq1")[:count]


def test_kitti_batch_poses_and_colmap_reconstruction(tmp_path, shared_data):
    from epipolar.bench.datasets import relative_pose

    images = _kitti(shared_data)
    names = [image.path.name for image in images]
    (tmp_path / "pairs.txt").write_text("".join(f"{names[i]} {names[i + 1]}\n" for i in range(10)))
    K = images[0].camera.K
    db, out, parquet = tmp_path / "kitti.db", tmp_path / "rows.jsonl", tmp_path / "rows.parquet"
    args = [
        EPIPOLAR,
        "batch",
        tmp_path / "pairs.txt",
        "--images",
        images[0].path.parent,
        "-o",
        out,
        "--K",
        f"{K[0, 0]},{K[1, 1]},{K[0, 2]},{K[1, 2]}",
        "--colmap",
        db,
        "--parquet",
        parquet,
        "--workers",
        "2",
        "-q",
    ]
    proc = subprocess.run([str(a) for a in args], capture_output=True, text=True, timeout=600)
    assert proc.returncode in (0, 1), proc.stderr
    rows = [json.loads(line) for line in out.read_text().splitlines()]
    assert len(rows) == 10
    by_pair = {row["pair"]: row for row in rows}
    for i in range(10):
        row = by_pair[f"{names[i]} {names[i + 1]}"]
        R_gt, t_gt = relative_pose(images[i], images[i + 1])
        R, t = np.asarray(row["pose"]["R"]), np.asarray(row["pose"]["t"])
        assert R.shape == (3, 3) and t.shape == (3,)
        assert max(rotation_error_deg(R, R_gt), translation_error_deg(t, t_gt, up_to_sign=False)) < 3.0
    import pyarrow.parquet as pq

    table = pq.read_table(parquet).to_pydict()
    assert np.asarray(table["pose.R"][0]).shape == (3, 3) and len(table["pose.t"][0]) == 3

    with sqlite3.connect(db) as connection:
        assert connection.execute("SELECT COUNT(*) FROM images").fetchone()[0] == 11
        assert connection.execute("SELECT COUNT(*) FROM keypoints WHERE rows > 0").fetchone()[0] == 11
        verified = connection.execute("SELECT COUNT(*) FROM two_view_geometries WHERE rows >= 15").fetchone()[
            0
        ]
        assert verified >= 8

    first = read_pair_matches(db, names[0], names[1])
    assert len(first) >= 15
    out2 = tmp_path / "one.json"
    args = [
        EPIPOLAR,
        "analyze",
        images[0].path,
        images[1].path,
        "--K",
        f"{K[0, 0]},{K[1, 1]},{K[0, 2]},{K[1, 2]}",
        "--matches-from",
        db,
        "--json",
        out2,
        "-q",
    ]
    proc = subprocess.run([str(a) for a in args], capture_output=True, text=True, timeout=300)
    assert proc.returncode in (0, 1), proc.stderr
    assert json.loads(out2.read_text())["matches"]["matcher"] == "colmap-verified"

    pycolmap = pytest.importorskip("pycolmap")
    options = pycolmap.IncrementalPipelineOptions()
    # COLMAP's defaults are for photo collections: an initial pair needs 16 deg of triangulation angle
    # and no forward motion. A forward-driving car gives neither; ORB-SLAM's 1 deg (our parallax check)
    # and COLMAP's own two-view minimum of 15 inliers for registering a frame suit a VO stretch.
    options.mapper.init_max_forward_motion = 1.0
    options.mapper.init_min_tri_angle = 1.0
    options.mapper.abs_pose_min_num_inliers = 15
    reconstructions = pycolmap.incremental_mapping(
        str(db), str(images[0].path.parent), str(tmp_path / "sparse"), options=options
    )
    assert reconstructions
    best = max(reconstructions.values(), key=lambda r: r.num_reg_images())
    assert best.num_reg_images() >= 10 and best.num_points3D() > 100
    assert best.compute_mean_reprojection_error() < 1.0
    poses = {image.name: image.cam_from_world() for image in best.images.values() if image.has_pose}
    for i in range(10):
        if names[i] in poses and names[i + 1] in poses:
            relative = poses[names[i + 1]] * poses[names[i]].inverse()
            R_gt, _ = relative_pose(images[i], images[i + 1])
            assert rotation_error_deg(relative.rotation.matrix(), R_gt) < 1.0


def test_cli_colmap_refuses_an_existing_database(tmp_path):
    (tmp_path / "pairs.txt").write_text("a.png b.png\n")
    (tmp_path / "x.db").write_text("")
    proc = subprocess.run(
        [
            EPIPOLAR,
            "batch",
            str(tmp_path / "pairs.txt"),
            "--images",
            str(tmp_path),
            "-o",
            str(tmp_path / "o.jsonl"),
            "--colmap",
            str(tmp_path / "x.db"),
        ],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2 and "--colmap" in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    proc = subprocess.run(
        [EPIPOLAR, "analyze", "a.png", "b.png", "--matches-from", str(tmp_path / "none.db")],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert proc.returncode == 2


def test_pose_columns_in_rows_parquet_and_sequence_entries(tmp_path):
    import pyarrow.parquet as pq

    from epipolar.batch.results import export_parquet, light_row
    from epipolar.batch.sequence import chosen_entry

    R = np.eye(3).tolist()
    ok = {
        "pair": "a b",
        "image1": "a",
        "image2": "b",
        "status": "ok",
        "verdict": "reliable",
        "configuration": "calibrated",
        "diagnosis": {"metrics": {"x": 1.0}, "reasons": []},
        "matches": {"num_matches": 10},
        "timings": {"total": 0.1},
        "pose": {"model": "E", "R": R, "t": [1.0, 0.0, 0.0], "num_points": 3},
    }
    uncalibrated = dict(ok, pair="a c", image2="c", pose=None)
    export_parquet([light_row(ok), light_row(uncalibrated)], tmp_path / "t.parquet")
    table = pq.read_table(tmp_path / "t.parquet").to_pydict()
    assert table["pose.R"] == [R, None] and table["pose.t"] == [[1.0, 0.0, 0.0], None]
    assert table["pose.model"] == ["E", None]
    entry = chosen_entry("a", "b", 1, ok)
    assert entry["pose"] == {"model": "E", "R": R, "t": [1.0, 0.0, 0.0]}
