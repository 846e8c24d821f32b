"""Pose from H on planar scenes: the E pose, the surviving homography solutions and ground truth.

Sets:
1. OpenCV's calibration sample (``../shared/data/calib/opencv_stereo_chessboard``): 13 views of a flat
   board from one camera, K and distortion from OpenCV's calibration of all 13 views, ground-truth
   motion from that calibration's per-view extrinsics; matches are the detected board corners
   (54 per view, sub-pixel), consecutive views (12 pairs).
2. Rendered textured planes (tests/render.py, ``planar=True``), seeds 0-4, SIFT matches of ``analyze``.
3. Strecha entry-P10 (a church facade with relief, gaps 1-4, 30 pairs), ``analyze``'s defaults: only the
   pairs it labels planar enter the row (a near-plane with depth, where E has evidence H lacks).

Error = max(rotation, signed translation direction) in degrees. "E ok" counts pairs whose E pose is
within 2 deg; "best H ok" pairs with an H solution within 2 deg; "E wrong branch" pairs where E picked
the other solution of the two-fold ambiguity (E within 2 deg of an H solution that is > 2 deg off);
"E vs nearest H" compares the E pose's error with that of the H solution nearest to it, on the pairs
where ``h_pose_agreement`` failed (E more accurate / H more accurate).

    .venv/bin/python benchmarks/planar_pose.py [--data ../shared/data]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import cv2
import numpy as np

import epipolar
from epipolar.geometry import rotation_error_deg, translation_error_deg

ROOT = Path(__file__).resolve().parents[1]


def _error(R, t, R_gt, t_gt) -> float:
    return max(rotation_error_deg(R, R_gt), translation_error_deg(t, t_gt, up_to_sign=False))


def _corners(path: Path) -> np.ndarray:
    gray = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
    _, corners = cv2.findChessboardCorners(gray, (9, 6))
    return cv2.cornerSubPix(gray, corners, (11, 11), (-1, -1), (3, 30, 0.01)).reshape(-1, 2).astype(float)


def chessboard_cases(data: Path):
    folder = data / "calib" / "opencv_stereo_chessboard"
    camera = epipolar.load_camera(folder / "left_intrinsics.yml")
    storage = cv2.FileStorage(str(folder / "left_intrinsics.yml"), cv2.FILE_STORAGE_READ)
    extrinsics = storage.getNode("extrinsic_parameters").mat()
    names = [f"left{k:02d}.jpg" for k in range(1, 15) if k != 10]
    for i in range(len(names) - 1):
        Ri, Rj = cv2.Rodrigues(extrinsics[i, :3])[0], cv2.Rodrigues(extrinsics[i + 1, :3])[0]
        R_gt = Rj @ Ri.T
        t_gt = extrinsics[i + 1, 3:] - R_gt @ extrinsics[i, 3:]
        matches = (_corners(folder / names[i]), _corners(folder / names[i + 1]))
        yield epipolar.analyze(folder / names[i], folder / names[i + 1], camera, matches=matches), R_gt, t_gt


def rendered_cases():
    sys.path.insert(0, str(ROOT / "tests"))
    from render import render_pair

    for seed in range(5):
        pair = render_pair(planar=True, seed=seed)
        yield epipolar.analyze(pair.image1, pair.image2, pair.K), pair.R, pair.t


def entry_cases(data: Path):
    from epipolar.bench.datasets import strecha_pairs

    for pair in strecha_pairs(data / "pose" / "strecha_entry-P10"):
        result = epipolar.analyze(pair.image1, pair.image2, pair.camera1, pair.camera2)
        if result.diagnosis.configuration == "planar":
            yield result, pair.R, pair.t


def row(name: str, cases) -> str:
    n = planar = e_ok = h_ok = wrong = single = agree = from_h = e_better = h_better = 0
    e_errors, h_errors, fit_errors = [], [], []
    for result, R_gt, t_gt in cases:
        n += 1
        planar += result.diagnosis.configuration == "planar"
        pose = result.pose
        fit = result.models["E"]
        fit_err = (
            _error(fit.R, fit.t, R_gt, t_gt) if fit.R is not None else _error(pose.R, pose.t, R_gt, t_gt)
        )
        fit_errors.append(fit_err)
        e_err = _error(pose.R, pose.t, R_gt, t_gt)
        from_h += pose.model == "H"
        errs = [_error(a.R, a.t, R_gt, t_gt) for a in pose.alternatives]
        best = min(errs, default=180.0)
        e_errors.append(e_err)
        h_errors.append(best)
        e_ok += e_err < 2
        h_ok += best < 2
        single += len(pose.alternatives) == 1
        reason = result.diagnosis.reason("h_pose_agreement")
        agree += reason is not None and reason.passed is True
        if reason is not None and reason.passed is False and pose.alternatives:
            nearest = min(pose.alternatives, key=lambda a: a.angle_to_e_deg)
            better = fit_err < _error(nearest.R, nearest.t, R_gt, t_gt)
            e_better, h_better = e_better + better, h_better + (not better)
        near = [e for a, e in zip(pose.alternatives, errs, strict=True) if (a.angle_to_e_deg or 180) < 2]
        wrong += bool(near) and min(near) > 2
    return (
        f"| {name} | {n} | {planar} | {np.median(fit_errors):.2f} | {e_ok} | {np.median(e_errors):.2f} "
        f"| {h_ok} | {np.median(h_errors):.2f} | {single} | {agree} | {wrong} | {e_better} / {h_better} "
        f"| {from_h} |"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "data")
    args = parser.parse_args()
    print(
        "| set | pairs | labelled planar | median E-pose err (deg) | final pose within 2 deg "
        "| median final pose err (deg) | best H within 2 deg | median best-H err (deg) | one H solution "
        "| h_pose_agreement passed | E wrong branch | E vs nearest H (failed agreement) | pose from H |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    print(row("chessboard (real, K known)", chessboard_cases(args.data)))
    print(row("rendered plane", rendered_cases()))
    print(row("entry-P10, pairs labelled planar", entry_cases(args.data)))


if __name__ == "__main__":
    main()
