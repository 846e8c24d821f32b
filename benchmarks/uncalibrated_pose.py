"""The pose sets analysed without K: is an uncalibrated ``reliable`` F right?

``benchmarks/verdicts.py`` judges uncalibrated verdicts only by their labels (homogr, kusvod2): no
pose set is run without its intrinsics. Here each pose pair (Strecha fountain-P11 and entry-P10
gaps 1-4, KITTI sequence 1, the ScanNet sample) is analysed on the same cached matches
(``verdicts.py``'s cache, the attempt its escalation chose) with no camera, and its F is judged by
what F alone fixes beyond a homography: the epipole. Error = angle (deg) between camera 2's centre
seen from camera 1 through the GT K (``K1^-1 e``, ``F e = 0``) and the GT direction ``-R^T t``, up
to sign: the translation-direction error of the pose this F would give with the right K. Precision
of ``reliable``: share of reliable pairs with error < 5 deg; recall: share of pairs with error
< 2 deg called reliable (``verdicts.py``'s definitions).

    PYTHONPATH=$PWD/src .venv/bin/python benchmarks/uncalibrated_pose.py [--sets ...] [--pairs]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import verdicts  # benchmarks/verdicts.py, beside this script

from epipolar import analyze
from epipolar.geometry import epipoles, translation_error_deg


def epipole_error_deg(case: verdicts.Case, F: np.ndarray) -> float:
    """Angle (deg, up to sign) between F's image-1 epipole through the GT K1 and camera 2's GT centre."""
    return epipole_error_from(case.camera1.K, case.R, case.t, F)


def epipole_error_from(K1, R, t, F: np.ndarray) -> float:
    """``epipole_error_deg`` from the GT K1 (3, 3) and ``cam2_from_cam1`` pose (R (3, 3), t (3,))."""
    ray = np.linalg.solve(np.asarray(K1), epipoles(F)[0])
    centre = -np.asarray(R).T @ np.asarray(t)
    return float(translation_error_deg(ray, centre, up_to_sign=True))


def run(data: Path, sets: list[str]) -> list[dict]:
    detection = verdicts.Detection("sift", 2000, 512)
    rows = []
    for case in verdicts.load_cases(data, sets):
        found, _ = verdicts.cached_matches(case, detection)
        result = analyze(case.image1, case.image2, matches=found, **detection.options())
        d, F = result.diagnosis, result.models.get("F")
        rows.append(
            {
                "set": case.set,
                "name": case.name,
                "error": 180.0 if F is None or not F.ok else epipole_error_deg(case, F.matrix),
                "verdict": d.verdict,
                "label": d.configuration,
                "failed": [r.check for r in d.failed],
                "h_inlier_ratio": d.metrics.get("h_inlier_ratio"),
                "off_plane_inliers": d.metrics.get("off_plane_inliers"),
                "refit": F is not None and F.ransac is not None,
            }
        )
    return rows


def print_rows(rows: list[dict]) -> None:
    print(
        "| set | pair | epipole error (deg) | F refitted | verdict | label | failed checks | H keeps "
        "| off H > 3 thr |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        h = "-" if r["h_inlier_ratio"] is None else f"{r['h_inlier_ratio']:.2f}"
        print(
            f"| {r['set']} | {r['name']} | {r['error']:.2f} | {'yes' if r['refit'] else 'no'} | "
            f"{r['verdict']} | {r['label']} | "
            f"{', '.join(r['failed']) or '-'} | {h} | {r['off_plane_inliers']} |"
        )


def print_summary(rows: list[dict]) -> None:
    print("\n| set | pairs | reliable | precision (error < 5 deg) | reliable > 10 deg | recall (< 2 deg) |")
    print("|---|---|---|---|---|---|")
    for name in dict.fromkeys(r["set"] for r in rows):
        part = [r for r in rows if r["set"] == name]
        err = np.array([r["error"] for r in part])
        rel = np.array([r["verdict"] == "reliable" for r in part])
        precision = f"{np.mean(err[rel] < 5):.2f}" if rel.any() else "-"
        recall = f"{np.mean(rel[err < 2]):.2f} ({(err < 2).sum()})" if (err < 2).any() else "- (0)"
        over = int(np.sum(rel & (err > 10)))
        print(f"| {name} | {len(part)} | {rel.sum()} | {precision} | {over} | {recall} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--data", type=Path, default=verdicts.DEFAULT_DATA)
    parser.add_argument("--sets", nargs="+", default=list(verdicts.POSE_SETS), choices=verdicts.POSE_SETS)
    parser.add_argument("--pairs", action="store_true", help="Also print every pair.")
    args = parser.parse_args()
    rows = run(args.data, args.sets)
    if args.pairs:
        print_rows(rows)
    print_summary(rows)


if __name__ == "__main__":
    main()
