"""End-to-end two-view pipeline on real pairs with ground-truth pose.

Compares, on the same image files in the same run (the methods take turns on each pair):
- the guide's recipe: ORB 2000 at full resolution, brute-force Hamming + ratio 0.75,
  ``cv2.findFundamentalMat`` (RANSAC, 1 px, 0.99), ``E = K2^T F K1``, ``cv2.recoverPose``;
- ``epipolar.analyze`` with its defaults (the resolution policy of ``epipolar.escalation`` on);
- ``epipolar.analyze`` with ``escalate=False`` (the first attempt only).

Pairs: Strecha fountain-P11 and entry-P10 gaps 1-4 (34 and 30 pairs), KITTI sequence 1 every 5th
frame with gaps 1/3/5/8 (39 pairs), from ../shared/data. Error = max(rotation, translation
direction) in degrees, a failure counts as 180. For analyze also the precision of its "reliable"
verdict (share of reliable pairs with error < 5 deg), the reliable pairs over 10 deg, its recall
(share of pairs with error < 2 deg called reliable) and the share of pairs that escalated; then the
issue-12 targets per set, met or not.

    .venv/bin/python benchmarks/pipeline.py [--data ../shared/data] [--sets fountain entry-P10 kitti1]
        [--records pairs.jsonl]

Times are wall-clock ms per pair including image decoding (and every attempt of an escalation), on
whatever machine runs it: compare rows of one run, not across runs. The CPU ms column (process time,
all threads) is steadier than wall time on a shared machine. benchmarks/pose.py prints the same
table after its fixed-match tables.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import cv2
import numpy as np

from epipolar import analyze
from epipolar.bench.datasets import PosePair, kitti_pairs, strecha_pairs
from epipolar.bench.metrics import pose_auc
from epipolar.geometry import pose_error_deg
from epipolar.twoview import stage_clock

DEFAULT_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"


def guide_recipe(pair: PosePair) -> tuple[np.ndarray, np.ndarray] | None:
    """The plain OpenCV recipe of the guide; None when OpenCV fails or finds nothing.

    ORB 2000 at full resolution, brute-force Hamming + ratio 0.75, ``findFundamentalMat`` RANSAC
    (1 px, 0.99), ``E = K2^T F K1``, ``recoverPose`` on F's inliers.
    """
    img1 = cv2.imread(str(pair.image1), cv2.IMREAD_GRAYSCALE)
    img2 = cv2.imread(str(pair.image2), cv2.IMREAD_GRAYSCALE)
    orb = cv2.ORB_create(nfeatures=2000)
    kp1, d1 = orb.detectAndCompute(img1, None)
    kp2, d2 = orb.detectAndCompute(img2, None)
    if d1 is None or d2 is None:
        return None
    knn = cv2.BFMatcher(cv2.NORM_HAMMING).knnMatch(d1, d2, k=2)
    good = [m for m in knn if len(m) == 2 and m[0].distance < 0.75 * m[1].distance]
    if len(good) < 8:
        return None
    pts1 = np.float64([kp1[m[0].queryIdx].pt for m in good])
    pts2 = np.float64([kp2[m[0].trainIdx].pt for m in good])
    K1, K2 = np.asarray(pair.camera1.K), np.asarray(pair.camera2.K)
    cv2.setRNGSeed(0)
    try:
        F, mask = cv2.findFundamentalMat(pts1, pts2, cv2.FM_RANSAC, 1.0, 0.99)
        if F is None or F.shape[0] < 3:
            return None
        E = K2.T @ F[:3] @ K1
        # recoverPose takes one K: pass normalized points when the cameras differ.
        n1 = cv2.undistortPoints(pts1.reshape(-1, 1, 2), K1, None).reshape(-1, 2)
        n2 = cv2.undistortPoints(pts2.reshape(-1, 1, 2), K2, None).reshape(-1, 2)
        _, R, t, _ = cv2.recoverPose(E, n1, n2, np.eye(3), mask=mask)
    except cv2.error:
        return None
    return R, t.ravel()


GUIDE = "guide's recipe (ORB 2000, F RANSAC, E, recoverPose)"
DEFAULTS = "epipolar.analyze (defaults, escalation on)"
#: Label -> analyze keyword options (None: the guide's recipe).
DEFAULT_METHODS: dict[str, dict | None] = {
    GUIDE: None,
    DEFAULTS: {},
    "epipolar.analyze (escalate=False)": {"escalate": False},
}
#: Precision counts reliable pairs under GOOD_DEG; recall is the share of pairs under RECALL_DEG
#: called reliable (docs/benchmarks.md); WRONG_DEG is "confidently wrong".
GOOD_DEG, RECALL_DEG, WRONG_DEG = 5.0, 2.0, 10.0


def print_header() -> None:
    print(
        "| set (pairs) | method | AUC@5 | AUC@10 | AUC@20 | median err (deg) | ms / pair | CPU ms / pair "
        f"| precision of reliable | reliable > {WRONG_DEG:g} deg | recall of reliable | escalated |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")


def _run_one(pair: PosePair, options: dict | None) -> dict:
    start, start_cpu = time.perf_counter(), time.process_time()
    if options is None:
        pose, verdict, attempts, stages = guide_recipe(pair), None, [], {}
    else:
        with stage_clock(time.process_time):  # the per-stage table is in CPU seconds
            result = analyze(pair.image1, pair.image2, pair.camera1, pair.camera2, **options)
        pose = None if result.pose is None else (result.pose.R, result.pose.t)
        verdict, attempts = result.verdict, list(result.diagnosis.attempts)
        stages = _stages(result)
    return {
        "pair": pair.name,
        "seconds": time.perf_counter() - start,
        "cpu": time.process_time() - start_cpu,
        "error": 180.0 if pose is None else float(pose_error_deg(pose[0], pose[1], pair.R, pair.t)),
        "verdict": verdict,
        "attempts": attempts,
        "stages": stages,
    }


#: analyze's timed stages (``TwoViewResult.timings``), in pipeline order.
STAGES = ("load", "detection", "matching", "estimation", "pose", "diagnosis")


def _stages(result) -> dict[str, dict[str, float]]:
    """CPU seconds per stage of the first attempt and of the finer ones (0 when none ran)."""
    attempts = result.diagnosis.attempts
    # A retry's summary of an attempt has no timings; it counts as 0 there.
    timed = [a.get("timings", {}) for a in attempts] if attempts else [result.timings]
    first = {stage: timed[0].get(stage, 0.0) for stage in STAGES}
    finer = {stage: sum(t.get(stage, 0.0) for t in timed[1:]) for stage in STAGES}
    return {"first": first, "finer": finer}


def print_stages(name: str, rows: list[dict], guide: list[dict]) -> None:
    """The per-stage table of analyze's defaults on one set: where the time of a pair goes."""
    guide_ms = 1000 * float(np.mean([r["cpu"] for r in guide]))
    escalated = [r for r in rows if len(r["attempts"]) > 1]
    print(
        f"\n| {name}: stage (CPU ms / pair, all {len(rows)} pairs) | first attempt | finer attempts "
        f"(mean over all pairs; {len(escalated)} escalated) | total | x the guide's {guide_ms:.0f} CPU ms |"
    )
    print("|---|---|---|---|---|")
    totals = [0.0, 0.0]
    for stage in STAGES:
        first = 1000 * float(np.mean([r["stages"]["first"][stage] for r in rows]))
        finer = 1000 * float(np.mean([r["stages"]["finer"][stage] for r in rows]))
        totals = [totals[0] + first, totals[1] + finer]
        both = first + finer
        print(f"| {stage} | {first:.0f} | {finer:.0f} | {both:.0f} | {both / guide_ms:.2f} |")
    both = sum(totals)
    print(f"| all stages | {totals[0]:.0f} | {totals[1]:.0f} | {both:.0f} | {both / guide_ms:.2f} |")


def run_set(
    name: str,
    pairs: list[PosePair],
    methods: dict[str, dict | None] | None = None,
    records: list | None = None,
) -> dict:
    """Print one row per method (methods run in turn on each pair so machine load hits them alike).

    Returns ``{label: {"auc", "seconds", "cpu", "precision", "wrong", "recall", "escalated"}}`` and
    under ``"_rows"`` every method's per-pair records; appends each record to ``records`` when given.
    """
    methods = methods or DEFAULT_METHODS
    rows = {label: [] for label in methods}
    for pair in pairs:
        for label, options in methods.items():
            rows[label].append(_run_one(pair, options))
            if records is not None:
                records.append({"set": name, "method": label, **rows[label][-1]})
    summary = {"_rows": rows}
    for label, options in methods.items():
        row = rows[label]
        errors = np.array([r["error"] for r in row])
        reliable = np.array([r["verdict"] == "reliable" for r in row])
        escalated = np.mean([len(r["attempts"]) > 1 for r in row])
        stats = {
            "auc": pose_auc(errors),
            "seconds": float(np.mean([r["seconds"] for r in row])),
            "cpu": float(np.mean([r["cpu"] for r in row])),
            "precision": float(np.mean(errors[reliable] < GOOD_DEG)) if reliable.any() else None,
            "wrong": int(np.count_nonzero(reliable & (errors > WRONG_DEG))),
            "recall": float(np.mean(reliable[errors < RECALL_DEG])) if (errors < RECALL_DEG).any() else None,
            "escalated": float(escalated),
        }
        summary[label] = stats
        judged = options is not None
        auc = stats["auc"]
        print(
            f"| {name} ({len(pairs)}) | {label} | {auc[0]:.1f} | {auc[1]:.1f} | {auc[2]:.1f} | "
            f"{np.median(errors):.2f} | {1000 * stats['seconds']:.0f} | {1000 * stats['cpu']:.0f} | "
            f"{_share(stats['precision']) if judged else '-'} | {stats['wrong'] if judged else '-'} | "
            f"{_share(stats['recall']) if judged else '-'} | {f'{escalated:.0%}' if judged else '-'} |",
            flush=True,
        )
    return summary


def _share(value: float | None) -> str:
    return "-" if value is None else f"{value:.2f}"


#: The targets of issue 12 for analyze's defaults, per pose set.
TARGETS = {"precision": 0.98, "recall": 0.90, "auc5": 92.0, "time": 1.5}


def target_lines(name: str, summary: dict) -> list[str]:
    """One line per target: the measured value and met / NOT met."""
    ours, guide = summary[DEFAULTS], summary[GUIDE]
    ratio = ours["seconds"] / guide["seconds"]
    cpu = ours["cpu"] / guide["cpu"]
    checks = [
        (
            "precision of reliable >= 0.98",
            ours["precision"],
            (ours["precision"] or 0) >= TARGETS["precision"],
        ),
        (f"no reliable pair > {WRONG_DEG:g} deg", ours["wrong"], ours["wrong"] == 0),
        ("recall >= 0.90", ours["recall"], (ours["recall"] or 0) >= TARGETS["recall"]),
        ("AUC@5 >= 92", round(ours["auc"][0], 1), ours["auc"][0] >= TARGETS["auc5"]),
        ("time <= 1.5x the guide's (wall)", f"{ratio:.2f}x (CPU {cpu:.2f}x)", ratio <= TARGETS["time"]),
    ]
    return [
        f"{name}: {what}: {value if not isinstance(value, float) else f'{value:.2f}'} "
        f"({'met' if ok else 'NOT met'})"
        for what, value, ok in checks
    ]


def sequence_check(root: Path) -> None:
    """``select_initial_pairs`` on KITTI sequence 1 (defaults): every chosen pair's error against GT.

    The sequence runs through the batch runner (cached features, no escalation); a chosen pair's
    pose is the one ``analyze(..., escalate=False)`` finds on the same frames (the same working copy,
    features and matches as the batch).
    """
    import tempfile

    from epipolar.batch.sequence import select_initial_pairs
    from epipolar.bench.datasets import _pair, kitti_images

    images = kitti_images(root)
    by_name = {image.path.name: image for image in images}
    with tempfile.TemporaryDirectory() as work:
        chosen, without, _ = select_initial_pairs(images[0].path.parent, images[0].camera, work, workers=1)
    errors = []
    for entry in chosen:
        pair = _pair(by_name[entry["reference"]], by_name[entry["frame"]])
        result = analyze(pair.image1, pair.image2, pair.camera1, pair.camera2, escalate=False)
        errors.append(pose_error_deg(result.pose.R, result.pose.t, pair.R, pair.t))
    errors_a = np.array(errors)
    over = int(np.count_nonzero(errors_a > GOOD_DEG))
    print(
        f"- sequence on kitti1 ({len(images)} frames): {len(chosen)} initialization pairs chosen "
        "(all reliable), "
        f"{len(without)} references without one; error median {np.median(errors_a):.2f} deg, "
        f"max {np.max(errors_a):.2f} deg; chosen pairs > {GOOD_DEG:g} deg: {over} "
        f"({'met' if over == 0 else 'NOT met'})"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA)
    names = ["fountain", "entry-P10", "kitti1"]
    parser.add_argument("--sets", nargs="+", default=names, choices=names)
    parser.add_argument("--records", type=Path, help="write every pair's result here (JSON lines)")
    parser.add_argument("--sequence", action="store_true", help="also check `sequence` on KITTI")
    args = parser.parse_args()
    loaders = {
        "fountain": lambda: strecha_pairs(args.data / "pose" / "strecha_fountain-P11"),
        "entry-P10": lambda: strecha_pairs(args.data / "pose" / "strecha_entry-P10"),
        "kitti1": lambda: kitti_pairs(args.data / "pose" / "kitti_odometry_seq1"),
    }
    print_header()
    records: list = []
    lines = []
    tables = []
    for name in args.sets:
        summary = run_set(name, loaders[name](), records=records)
        lines += target_lines(name, summary)
        tables.append((name, summary["_rows"][DEFAULTS], summary["_rows"][GUIDE]))
    for name, rows, guide in tables:
        print_stages(name, rows, guide)
    print()
    for line in lines:
        print(f"- {line}")
    if args.sequence:
        sequence_check(args.data / "pose" / "kitti_odometry_seq1")
    if args.records:
        args.records.write_text("".join(json.dumps(r) + "\n" for r in records))


if __name__ == "__main__":
    main()
