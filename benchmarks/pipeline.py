"""End-to-end two-view pipeline on real pairs with ground-truth pose.

Compares, on the same image files in the same run:
- the guide's recipe: ORB 2000 at full resolution, brute-force Hamming + ratio 0.75,
  ``cv2.findEssentialMat`` (RANSAC, 0.999, 1 px) + ``cv2.recoverPose``;
- ``epipolar.analyze`` with its defaults, and with ORB 4000 at full resolution (the defaults before
  the relative-pose issue).

Pairs: Strecha fountain-P11 gaps 1-4 (34 pairs), KITTI sequence 1 every 5th frame with gaps 1/3/5/8
(39 pairs), from ../shared/data. Error = max(rotation, translation direction) in degrees, a failure
counts as 180. For analyze also the precision of its "reliable" verdict (share of reliable pairs with
error < 5 deg) and its recall (share of pairs with error < 2 deg called reliable).

    .venv/bin/python benchmarks/pipeline.py [--data ../shared/data] [--sets fountain kitti1]

Prints a Markdown table (the one in docs/benchmarks.md). Times are wall-clock ms per pair including
image decoding, on whatever machine runs it: compare rows of one run, not across runs. The CPU ms
column (process time, all threads) is steadier than wall time on a shared machine. benchmarks/pose.py
prints the same table after its fixed-match tables.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import cv2
import numpy as np

from epipolar import analyze
from epipolar.bench.datasets import PosePair, kitti_pairs, strecha_pairs
from epipolar.bench.metrics import pose_auc
from epipolar.geometry import pose_error_deg

DEFAULT_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"


def guide_recipe(pair: PosePair) -> tuple[np.ndarray, np.ndarray] | None:
    """The plain OpenCV recipe of the guide; None when OpenCV fails or finds nothing."""
    img1 = cv2.imread(str(pair.image1), cv2.IMREAD_GRAYSCALE)
    img2 = cv2.imread(str(pair.image2), cv2.IMREAD_GRAYSCALE)
    orb = cv2.ORB_create(nfeatures=2000)
    kp1, d1 = orb.detectAndCompute(img1, None)
    kp2, d2 = orb.detectAndCompute(img2, None)
    if d1 is None or d2 is None:
        return None
    knn = cv2.BFMatcher(cv2.NORM_HAMMING).knnMatch(d1, d2, k=2)
    good = [m for m in knn if len(m) == 2 and m[0].distance < 0.75 * m[1].distance]
    if len(good) < 5:
        return None
    pts1 = np.float64([kp1[m[0].queryIdx].pt for m in good])
    pts2 = np.float64([kp2[m[0].trainIdx].pt for m in good])
    K = np.asarray(pair.camera1.K)
    try:
        E, mask = cv2.findEssentialMat(pts1, pts2, K, cv2.RANSAC, 0.999, 1.0)
        if E is None or E.shape != (3, 3):
            E = None if E is None else E[:3]
        if E is None:
            return None
        _, R, t, _ = cv2.recoverPose(E, pts1, pts2, K, mask=mask)
    except cv2.error:
        return None
    return R, t.ravel()


#: Label -> analyze keyword options (None: the guide's recipe).
DEFAULT_METHODS: dict[str, dict | None] = {
    "guide's recipe (ORB 2000, RANSAC + recoverPose)": None,
    "epipolar.analyze (defaults)": {},
    "epipolar.analyze (ORB 4000, full resolution)": {
        "features": "orb",
        "max_features": 4000,
        "max_image_side": None,
    },
}


def print_header() -> None:
    print(
        "| set (pairs) | method | AUC@5 | AUC@10 | AUC@20 | median err (deg) | ms / pair | CPU ms / pair "
        "| precision of reliable | recall of reliable |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|")


def run_set(name: str, pairs: list[PosePair], methods: dict[str, dict | None] | None = None) -> dict:
    """Print one row per method (methods run in turn on each pair so machine load hits them alike).

    Returns ``{label: {"auc": [AUC@5, @10, @20], "seconds": mean wall s, "cpu": mean CPU s}}``.
    """
    methods = methods or DEFAULT_METHODS
    stats = {label: {"errors": [], "seconds": [], "cpu": [], "reliable": []} for label in methods}
    for pair in pairs:
        for label, options in methods.items():
            start, start_cpu = time.perf_counter(), time.process_time()
            if options is None:
                pose = guide_recipe(pair)
                verdict = None
            else:
                result = analyze(pair.image1, pair.image2, pair.camera1, pair.camera2, **options)
                pose = None if result.pose is None else (result.pose.R, result.pose.t)
                verdict = result.verdict
            row = stats[label]
            row["seconds"].append(time.perf_counter() - start)
            row["cpu"].append(time.process_time() - start_cpu)
            row["errors"].append(180.0 if pose is None else pose_error_deg(pose[0], pose[1], pair.R, pair.t))
            row["reliable"].append(verdict == "reliable")
    summary = {}
    for label, options in methods.items():
        row = stats[label]
        errors_a, reliable_a = np.array(row["errors"]), np.array(row["reliable"])
        auc = pose_auc(errors_a)
        if options is None:
            precision = recall = "-"
        else:
            precision = f"{np.mean(errors_a[reliable_a] < 5):.2f}" if reliable_a.any() else "-"
            good = errors_a < 2
            recall = f"{np.mean(reliable_a[good]):.2f}" if good.any() else "-"
        print(
            f"| {name} ({len(pairs)}) | {label} | {auc[0]:.1f} | {auc[1]:.1f} | {auc[2]:.1f} | "
            f"{np.median(errors_a):.2f} | {1000 * np.mean(row['seconds']):.0f} | "
            f"{1000 * np.mean(row['cpu']):.0f} | {precision} | {recall} |",
            flush=True,
        )
        summary[label] = {"auc": auc, "seconds": np.mean(row["seconds"]), "cpu": np.mean(row["cpu"])}
    return summary


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA)
    parser.add_argument("--sets", nargs="+", default=["fountain", "kitti1"], choices=["fountain", "kitti1"])
    args = parser.parse_args()
    loaders = {
        "fountain": lambda: strecha_pairs(args.data / "pose" / "strecha_fountain-P11"),
        "kitti1": lambda: kitti_pairs(args.data / "pose" / "kitti_odometry_seq1"),
    }
    print_header()
    for name in args.sets:
        run_set(name, loaders[name]())


if __name__ == "__main__":
    main()
