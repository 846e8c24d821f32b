"""Learned matching (the `learned` extra: XFeat + LighterGlue, ALIKED + LightGlue) against SIFT on every
shared pose set.

Protocol (benchmarks/pose.py's, docs/BENCHMARKS.md): SIFT 4000 + brute-force L2 + ratio 0.8 on images
downscaled so the longer side is 1024 px (K scaled to match) against XFeat + LighterGlue (4096
keypoints) and ALIKED + LightGlue (2048) at 1024 px; the same estimator for all, ``epipolar.estimate_pose``
with its defaults (PoseLib, 1 px at the working resolution); error = max(rotation, translation
direction) in degrees, a failure counts as 180; AUC at 5 / 10 / 20 deg. ``--seeds N`` estimates each
pair's pose with RANSAC seeds 0 ... N-1 and shows the mean AUC over them with its range (min-max):
the spread that sampling alone gives. ``--xfeat-sides`` / ``--aliked-sides`` add rows at other
working sides (a sweep: on a set with few matches per pair, how much equivalent preprocessing moves
the AUC); ``--aliked-budgets`` rows with other keypoint budgets at 1024 px.

Each (set, method) runs in a fresh process, so "peak MB" is that process's peak resident memory
(Python, OpenCV, torch and the model included). "s / pair" is detection of both images + matching +
estimation, the model load (once per process) excluded and shown apart. The verdict columns run
``epipolar.analyze`` on the same matches (with that method's detector, budget and side) and count
the pairs it calls reliable, and of those the ones whose pose is more than 10 deg off.

    .venv/bin/python benchmarks/learned.py [--data ../shared/data] [--max-pairs N] [--sets scannet ...]
        [--seeds N] [--xfeat-sides 640 800 ...] [--aliked-sides 640 800 ...] [--aliked-budgets 4096]
"""

from __future__ import annotations

import argparse
import multiprocessing
import resource
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

DEFAULT_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"
SIFT_SIDE = 1024
WRONG_DEG = 10.0
SIFT = "SIFT 4000 + ratio 0.8"


def methods(
    sides: dict[str, list[int]], budgets: dict[str, list[int]] | None = None
) -> dict[str, tuple[str, int, int | None, dict]]:
    """label: (detector, budget, working side, AnalyzeOptions overrides of analyze on the same matches).

    SIFT, XFeat + LighterGlue at issue 16's recipe (4096 keypoints, 1024 px), ALIKED + LightGlue at
    LightGlue's budget (2048) and 1024 px, then each detector at the other working sides of
    ``sides`` (detector: sides) and at 1024 px with the other budgets of ``budgets``. The
    ``learned`` preset is one of these rows.
    """
    budgets = budgets or {}
    out = {SIFT: ("sift", 4000, SIFT_SIDE, {"features": "sift", "max_features": 4000})}
    for detector, matcher, default_budget in LEARNED:
        variants = [(LEARNED_SIDE, default_budget)]
        variants += [(side, default_budget) for side in sides.get(detector, [])]
        variants += [(LEARNED_SIDE, budget) for budget in budgets.get(detector, [])]
        for side, budget in dict.fromkeys(variants):
            label = f"{LEARNED_NAMES[detector]} {budget} + {matcher} at {side} px"
            options = {"features": detector, "max_features": budget, "max_image_side": side}
            out[label] = (detector, budget, side, options)
    return out


#: The learned detectors, their matcher and keypoint budget (the references' own).
LEARNED = [("xfeat", "LighterGlue", 4096), ("aliked", "LightGlue", 2048)]
LEARNED_NAMES = {"xfeat": "XFeat", "aliked": "ALIKED"}
LEARNED_SIDE = 1024


SETS = {
    "scannet": "superglue_scannet_sample",
    "fountain": "strecha_fountain-P11",
    "entry": "strecha_entry-P10",
    "kitti1": "kitti_odometry_seq1",
}


def load_pairs(name: str, data: Path, max_pairs: int | None):
    from epipolar.bench.datasets import kitti_pairs, scannet_pairs, strecha_pairs

    root = data / "pose" / SETS[name]
    pairs = {"scannet": scannet_pairs, "kitti1": kitti_pairs}.get(name, strecha_pairs)(root)
    if max_pairs is not None and len(pairs) > max_pairs:  # evenly spread, so every gap stays represented
        pairs = [pairs[i] for i in np.linspace(0, len(pairs) - 1, max_pairs).round().astype(int)]
    return pairs


def pose_errors(found, cam1, cam2, pair, seeds: int) -> list[float]:
    """Pose error (deg) of ``estimate_pose`` on these matches with RANSAC seeds 0 ... seeds-1 (180: none)."""
    import epipolar
    from epipolar.geometry import pose_error_deg

    errors = []
    for seed in range(seeds):
        error = 180.0
        if len(found) >= 5:
            pose = epipolar.estimate_pose(found.pts1, found.pts2, cam1, cam2, seed=seed)
            if pose.ok:
                error = pose_error_deg(pose.R, pose.t, pair.R, pair.t)
        errors.append(error)
    return errors


def run_method(name: str, method: tuple, data: str, max_pairs: int | None, seeds: int = 1) -> dict:
    """Evaluate one method (a value of :func:`methods`) on one set in this (fresh) process."""
    import epipolar
    from epipolar.features import detect, match
    from epipolar.geometry import pose_error_deg
    from epipolar.io.images import load_image
    from epipolar.results import Matches
    from epipolar.twoview import working_gray

    detector, budget, side, analyze_options = method
    load_s = 0.0
    if detector in LEARNED_NAMES:
        from epipolar.learned.models import load_learned

        tic = time.perf_counter()
        load_learned(detector)
        load_s = time.perf_counter() - tic
    out = {"errors": [], "seconds": [], "cpu": [], "reliable": 0, "reliable_wrong": 0, "matches": []}
    for pair in load_pairs(name, Path(data), max_pairs):
        images = [load_image(pair.image1, "image1"), load_image(pair.image2, "image2")]
        tic, cpu = time.perf_counter(), time.process_time()
        features, scales = [], []
        for image in images:
            gray, scale = working_gray(image, side)
            features.append(detect(gray, detector, budget))
            scales.append(np.array(scale))
        found = match(features[0], features[1], ratio=0.8)
        cam1, cam2 = pair.camera1.scaled(*scales[0]), pair.camera2.scaled(*scales[1])
        errors = pose_errors(found, cam1, cam2, pair, 1)
        out["seconds"].append(time.perf_counter() - tic)
        out["cpu"].append(time.process_time() - cpu)
        out["errors"].append(errors + pose_errors(found, cam1, cam2, pair, seeds)[1:])
        out["matches"].append(len(found))
        # The verdict on the same matches, in input-image pixels with the input cameras.
        full = Matches(
            (np.asarray(found.pts1) + 0.5) / scales[0] - 0.5,
            (np.asarray(found.pts2) + 0.5) / scales[1] - 0.5,
            found.indices, found.distances, found.ratios, found.detector, found.matcher, dict(found.counts),
        )  # fmt: skip
        result = epipolar.analyze(
            images[0], images[1], pair.camera1, pair.camera2, matches=full, **analyze_options
        )
        if result.verdict == "reliable":
            out["reliable"] += 1
            pose = result.pose
            off = 180.0 if pose is None else pose_error_deg(pose.R, pose.t, pair.R, pair.t)
            out["reliable_wrong"] += int(off > WRONG_DEG)
    out["load_s"] = load_s
    out["peak_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    return out


def auc_cells(errors: list[list[float]]) -> tuple[np.ndarray, list[str]]:
    """Mean AUC@5/10/20 over the seeds (columns of ``errors``, (pairs, seeds)) and its table cells
    ("mean" with one seed, "mean (min-max)" with several)."""
    from epipolar.bench.metrics import pose_auc

    per_seed = np.array([pose_auc(column) for column in np.asarray(errors).T])  # (seeds, 3)
    mean = per_seed.mean(axis=0)
    if len(per_seed) == 1:
        return mean, [f"{m:.1f}" for m in mean]
    low, high = per_seed.min(axis=0), per_seed.max(axis=0)
    return mean, [f"{m:.1f} ({lo:.1f}-{hi:.1f})" for m, lo, hi in zip(mean, low, high, strict=True)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA)
    parser.add_argument("--max-pairs", type=int, default=None, help="at most this many pairs per set")
    parser.add_argument("--sets", nargs="+", choices=sorted(SETS), default=list(SETS))
    parser.add_argument("--seeds", type=int, default=1, help="RANSAC seeds 0 ... N-1 per pair")
    parser.add_argument("--xfeat-sides", nargs="*", type=int, default=[], help="more XFeat working sides")
    parser.add_argument("--aliked-sides", nargs="*", type=int, default=[], help="more ALIKED working sides")
    parser.add_argument("--aliked-budgets", nargs="*", type=int, default=[], help="more ALIKED budgets")
    args = parser.parse_args()
    print(
        "| set (pairs) | method | AUC@5 | AUC@10 | AUC@20 | median matches | s / pair | CPU s / pair | "
        "model load s | peak MB | analyze: reliable | reliable and > 10 deg off |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    spawn = multiprocessing.get_context("spawn")
    summary = []
    for name in args.sets:
        rows = {}
        sides = {"xfeat": args.xfeat_sides, "aliked": args.aliked_sides}
        for label, method in methods(sides, {"aliked": args.aliked_budgets}).items():
            with ProcessPoolExecutor(1, mp_context=spawn) as pool:
                job = pool.submit(run_method, name, method, str(args.data), args.max_pairs, args.seeds)
                row = rows[label] = job.result()
            row["auc"], cells = auc_cells(row["errors"])
            print(
                f"| {name} ({len(row['errors'])}) | {label} | {' | '.join(cells)} | "
                f"{np.median(row['matches']):.0f} | {np.mean(row['seconds']):.2f} | "
                f"{np.mean(row['cpu']):.2f} | "
                f"{row['load_s']:.1f} | {row['peak_mb']:.0f} | {row['reliable']} | {row['reliable_wrong']} |",
                flush=True,
            )
        sift = rows[SIFT]
        for label, row in rows.items():
            if label != SIFT:
                summary.append(
                    f"{name}, {label}: AUC@5 - SIFT = {row['auc'][0] - sift['auc'][0]:+.1f}, "
                    f"AUC@10 = {row['auc'][1]:.1f}, time / SIFT = "
                    f"{np.mean(row['seconds']) / np.mean(sift['seconds']):.1f}x"
                )
    print()
    for line in summary:
        print(f"- {line}")


if __name__ == "__main__":
    main()
