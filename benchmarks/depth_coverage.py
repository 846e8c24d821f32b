"""The ``depth_coverage`` check: how much of the image the parallax that fixes an uncalibrated F covers.

Two tables:

1. Synthetic, exact answers: a plane of 300 points and 30 correct points of a second depth layer
   (``epipolar.synthetic.make_scene``, depths 2-4, noise 0.3 px, scenes 0-9), the layer's image-1
   positions either inside one 120 px square at the image centre (a small object in front of a
   facade) or spread over the image. Analysed without K on exact one-to-one distinctive matches;
   error = angle (deg, up to sign) between F's image-1 epipole through the true K and camera 2's
   centre. The claim of the check: one small region fixes the epipole worse than the same evidence
   spread out.
2. Every shared pair analysed without K (``benchmarks/verdicts.py``'s cached matches, the attempt its
   escalation chose; the pose sets without their K, the label sets as they are): the off-plane
   inliers' hull share (``off_plane_hull_share``, the worse image) where the homography check passed
   (depth shown), smallest first, with the verdict and, on the pose sets, the epipole's error; on
   kusvod2 the median Sampson distance (px) of its hand-verified points (``_vpts.mat``) under the F
   analyze returned (what its F is where it was checked).

    PYTHONPATH=$PWD/src .venv/bin/python benchmarks/depth_coverage.py [--rows 12]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import uncalibrated_pose  # benchmarks/uncalibrated_pose.py, beside this script
import verdicts

from epipolar import analyze
from epipolar.config import DiagnosisOptions
from epipolar.geometry import sampson_distance
from epipolar.results import Matches
from epipolar.synthetic import make_scene

SIZE = (1024, 768)
BLANK = np.zeros((SIZE[1], SIZE[0]), dtype=np.uint8)
SETS = ["fountain", "entry", "kitti1", "homogr", "kusvod2", "graf_box"]


def _exact_matches(pts1: np.ndarray, pts2: np.ndarray) -> Matches:
    """One-to-one matches with distinctive ratio-test values (so every count of the planar test sees them)."""
    n = len(pts1)
    ratios = np.random.default_rng(0).uniform(0.2, 0.65, n)
    indices = np.stack([np.arange(n), np.arange(n)], axis=1)
    return Matches(pts1, pts2, indices, np.ones(n), ratios, "sift", "bf+ratio", {"matches": n})


def synthetic_row(window: float | None, seeds: range) -> dict:
    errors, failed = [], 0
    for seed in seeds:
        plane = make_scene(seed=seed, n_points=300, noise_px=0.3, planar=True)
        layer = make_scene(seed=seed, n_points=3000, noise_px=0.3, depth_range=(2.0, 4.0))
        rows = np.arange(len(layer.pts1))
        if window is not None:
            corner = np.asarray(SIZE) / 2 - window / 2
            rows = rows[np.all((layer.pts1 >= corner) & (layer.pts1 < corner + window), axis=1)]
        rows = rows[:30]
        pts1 = np.vstack([plane.pts1, layer.pts1[rows]])
        pts2 = np.vstack([plane.pts2, layer.pts2[rows]])
        result = analyze(BLANK, BLANK, matches=_exact_matches(pts1, pts2))
        F = result.models["F"]
        if not F.ok:
            errors.append(180.0)
            continue
        errors.append(uncalibrated_pose.epipole_error_from(plane.K1, plane.R, plane.t, F.matrix))
        failed += result.diagnosis.reason("depth_coverage").passed is False
    errors = np.array(errors)
    return {"errors": errors, "failed": failed}


def shared_rows(data: Path) -> list[dict]:
    detection = verdicts.Detection("sift", 2000, 512)
    rows = []
    for case in verdicts.load_cases(data, SETS):
        found, _ = verdicts.cached_matches(case, detection)
        result = analyze(case.image1, case.image2, matches=found, **detection.options())
        d = result.diagnosis
        share = d.metrics.get("off_plane_hull_share")
        if share is None or d.reason("homography").passed is not True:
            continue
        F = result.models["F"]
        error = uncalibrated_pose.epipole_error_deg(case, F.matrix) if case.R is not None else None
        verified = _verified_points(case)
        on_verified = None if verified is None else float(np.median(sampson_distance(F.matrix, *verified)))
        rows.append(
            {
                "set": case.set,
                "name": case.name,
                "share": share,
                "off": d.metrics.get("off_plane_inliers"),
                "verdict": d.verdict,
                "error": error,
                "verified": on_verified,
            }
        )
    return sorted(rows, key=lambda r: r["share"])


def _verified_points(case) -> tuple[np.ndarray, np.ndarray] | None:
    """kusvod2's hand-verified correspondences of a pair (image A, image B pixels), else None."""
    from scipy.io import loadmat

    path = Path(case.image1).parent / f"{case.name}_vpts.mat"
    if case.set != "kusvod2" or not path.exists():
        return None
    raw = loadmat(path, squeeze_me=True, struct_as_record=False)["validation"].pts
    return (raw[0:2] / raw[2]).T, (raw[3:5] / raw[5]).T


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=verdicts.DEFAULT_DATA)
    parser.add_argument("--rows", type=int, default=12, help="the smallest hull shares shown")
    args = parser.parse_args()
    bound = DiagnosisOptions().min_hull_area_share
    seeds = range(10)
    print(
        "| 30 off-plane points (synthetic, 10 scenes, 0.3 px) | epipole error median (deg) "
        "| over 2 deg | max | depth_coverage failed |"
    )
    print("|---|---|---|---|---|")
    for label, window in (
        ("in one 120 px square (1.8 % of the image)", 120.0),
        ("spread over the image", None),
    ):
        row = synthetic_row(window, seeds)
        e = row["errors"]
        print(
            f"| {label} | {np.median(e):.2f} | {int(np.sum(e > 2.0))} of {len(e)} | {e.max():.1f} | "
            f"{row['failed']} of {len(e)} |",
            flush=True,
        )
    rows = shared_rows(args.data)
    print(f"\nShared pairs without K, depth shown, smallest off-plane hull first (bound {bound:.0%}):\n")
    print(
        "| set | pair | off-plane inliers | hull share (worse image) | depth_coverage | verdict "
        "| epipole error (deg) | verified points, median Sampson (px) |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for r in rows[: args.rows]:
        error = "-" if r["error"] is None else f"{r['error']:.2f}"
        verified = "-" if r["verified"] is None else f"{r['verified']:.2f}"
        state = "passed" if r["share"] >= bound else "failed"
        print(
            f"| {r['set']} | {r['name']} | {r['off']} | {r['share']:.2%} | {state} | {r['verdict']} "
            f"| {error} | {verified} |"
        )
    failed = [r for r in rows if r["share"] < bound]
    names = ", ".join(r["name"] for r in failed)
    print(f"\n- {len(failed)} of {len(rows)} pairs with depth shown fail: {names}")


if __name__ == "__main__":
    main()
