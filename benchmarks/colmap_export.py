"""Poses out of a batch and the COLMAP export, on a short KITTI stretch with ground truth.

Protocol: the first 11 frames of ``../shared/data/pose/kitti_odometry_seq1``, the 10 consecutive pairs,
``run_batch`` with the default options and KITTI's K (2 worker processes), ``keep_matches=True``;
pose error per row = max(rotation, signed translation direction) against ``poses.txt``. The database
is written by ``export_colmap`` and reconstructed by ``pycolmap.incremental_mapping`` with the
initial-pair bounds a forward-driving stretch needs (docs/batch.md); the reconstruction's relative
rotations between consecutive registered frames are compared with ground truth. Times are wall
seconds on a loaded 2-core machine: compare the export with the batch of the same run only.

    .venv/bin/python benchmarks/colmap_export.py [--data ../shared/data]
"""

from __future__ import annotations

import argparse
import sqlite3
import tempfile
import time
from pathlib import Path

import numpy as np

from epipolar.batch.cache import FeatureSettings
from epipolar.batch.cameras import CameraSet
from epipolar.batch.colmap_export import export_colmap
from epipolar.batch.pairs import Pair
from epipolar.batch.results import read_rows
from epipolar.batch.runner import run_batch
from epipolar.bench.datasets import kitti_images, relative_pose
from epipolar.config import AnalyzeOptions
from epipolar.geometry import rotation_error_deg, translation_error_deg

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "data")
    args = parser.parse_args()
    images = kitti_images(args.data / "pose" / "kitti_odometry_seq1")[:11]
    work = Path(tempfile.mkdtemp(prefix="epipolar-colmap-"))
    pairs = [Pair(images[i].path.name, images[i + 1].path.name) for i in range(10)]
    cameras = CameraSet(default=images[0].camera)
    tic = time.perf_counter()
    run_batch(
        pairs,
        images[0].path.parent,
        work / "rows.jsonl",
        cameras=cameras,
        cache_root=work / "cache",
        workers=2,
        executor="processes",
        keep_matches=True,
    )
    batch_s = time.perf_counter() - tic
    rows = {row["pair"]: row for row in read_rows(work / "rows.jsonl")}
    errors = []
    for i, pair in enumerate(pairs):
        R_gt, t_gt = relative_pose(images[i], images[i + 1])
        pose = rows[pair.key]["pose"]
        R, t = np.asarray(pose["R"]), np.asarray(pose["t"])
        errors.append(max(rotation_error_deg(R, R_gt), translation_error_deg(t, t_gt, up_to_sign=False)))
    tic = time.perf_counter()
    counts = export_colmap(
        rows.values(),
        work / "kitti.db",
        work / "cache",
        FeatureSettings.from_options(AnalyzeOptions()),
        cameras,
    )
    export_s = time.perf_counter() - tic
    with sqlite3.connect(work / "kitti.db") as connection:
        keypoints = connection.execute("SELECT SUM(rows) FROM keypoints").fetchone()[0]
        inliers = connection.execute("SELECT SUM(rows) FROM two_view_geometries").fetchone()[0]
    print(
        "| rows with a pose | pose err median / max (deg) | images | keypoints | verified pairs "
        "| verified matches | batch s | export s (x batch) |"
    )
    print("|---|---|---|---|---|---|---|---|")
    print(
        f"| {len(errors)} | {np.median(errors):.2f} / {max(errors):.2f} | {counts['images']} | {keypoints} "
        f"| {counts['verified']} | {inliers} | {batch_s:.2f} | {export_s:.3f} ({export_s / batch_s:.3f}) |"
    )
    _mapping(work, images)


def _mapping(work: Path, images) -> None:
    try:
        import pycolmap
    except ImportError:
        print("pycolmap is not installed (pip install -e '.[bench]'): no reconstruction")
        return
    options = pycolmap.IncrementalPipelineOptions()
    options.mapper.init_max_forward_motion = 1.0
    options.mapper.init_min_tri_angle = 1.0
    options.mapper.abs_pose_min_num_inliers = 15
    tic = time.perf_counter()
    found = pycolmap.incremental_mapping(
        str(work / "kitti.db"), str(images[0].path.parent), str(work / "sparse"), options=options
    )
    seconds = time.perf_counter() - tic
    best = max(found.values(), key=lambda r: r.num_reg_images())
    poses = {image.name: image.cam_from_world() for image in best.images.values() if image.has_pose}
    names = [image.path.name for image in images]
    rot = []
    for i in range(10):
        if names[i] in poses and names[i + 1] in poses:
            relative = poses[names[i + 1]] * poses[names[i]].inverse()
            rot.append(
                rotation_error_deg(relative.rotation.matrix(), relative_pose(images[i], images[i + 1])[0])
            )
    print()
    print(
        "| pycolmap models | registered images | 3D points | mean reprojection error (px) "
        "| consecutive rotation err median / max (deg) | mapping s |"
    )
    print("|---|---|---|---|---|---|")
    print(
        f"| {len(found)} | {best.num_reg_images()} / {len(images)} | {best.num_points3D()} "
        f"| {best.compute_mean_reprojection_error():.3f} | {np.median(rot):.3f} / {max(rot):.3f} "
        f"| {seconds:.2f} |"
    )


if __name__ == "__main__":
    main()
