"""A batch's results as a COLMAP database: keypoints from the feature cache, matches and verified
geometries from the rows (``run_batch(..., keep_matches=True)`` puts them there)."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np

from epipolar.batch.cache import FeatureCache, FeatureSettings
from epipolar.batch.cameras import CameraSet
from epipolar.errors import InputError
from epipolar.io.colmap_db import CONFIG_IDS, ImageEntry, PairGeometry, write_database


def export_colmap(
    rows: Iterable[dict[str, Any]],
    db_path: str | Path,
    cache_root: str | Path,
    settings: FeatureSettings,
    cameras: CameraSet | None = None,
) -> dict[str, int]:
    """Write the COLMAP database of a batch's rows; returns counts (images, pairs, verified, skipped).

    A pair is verified (written to ``two_view_geometries``) when its verdict is not "unreliable" and
    its configuration is one COLMAP knows; its inliers are the primary model's (E, else F). Rows
    without the ``colmap`` record (error rows, rows of an earlier run without ``--colmap``) are
    skipped and counted.
    """
    cameras = cameras or CameraSet()
    cache = FeatureCache(cache_root, settings)
    images: dict[str, ImageEntry] = {}
    pairs: list[PairGeometry] = []
    skipped = 0
    for row in rows:
        record = row.get("colmap")
        if row.get("status") != "ok" or record is None:
            skipped += 1
            continue
        for name, digest in zip((row["image1"], row["image2"]), record["digests"], strict=True):
            if name not in images:
                images[name] = _image_entry(cache, name, digest, cameras)
        trusted = row.get("verdict") != "unreliable" and row.get("configuration") in CONFIG_IDS
        pose = row.get("pose") or {}
        pairs.append(
            PairGeometry(
                row["image1"],
                row["image2"],
                np.asarray(record["matches"], dtype=np.int64).reshape(-1, 2),
                np.asarray(record["inliers"] if trusted else [], dtype=np.int64).reshape(-1, 2),
                row.get("configuration", "degenerate"),
                *(None if record.get(k) is None else np.asarray(record[k]) for k in ("F", "E", "H")),
                R=None if pose.get("R") is None else np.asarray(pose["R"]),
                t=None if pose.get("t") is None else np.asarray(pose["t"]),
            )
        )
    write_database(db_path, sorted(images.values(), key=lambda e: e.name), pairs)
    verified = sum(p.inliers.shape[0] > 0 for p in pairs)
    return {"images": len(images), "pairs": len(pairs), "verified": verified, "skipped": skipped}


def _image_entry(cache: FeatureCache, name: str, digest: str, cameras: CameraSet) -> ImageEntry:
    cached = cache.load(digest)
    if cached is None:
        raise InputError(f"--colmap: the features of {name} are not in the cache {cache.root}")
    features, size = cached
    return ImageEntry(name, size, cameras.camera_of(name), features.pts)
