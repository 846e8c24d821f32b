"""Pose from H on planar scenes: the E pose, the surviving homography solutions and ground truth.

Sets:
1. OpenCV's calibration sample (``../shared/data/calib/opencv_stereo_chessboard``): 13 views of a flat
   board from one camera, K and distortion from OpenCV's calibration of all 13 views, ground-truth
   motion from that calibration's per-view extrinsics; matches are the detected board corners
   (54 per view, sub-pixel), consecutive views (12 pairs).
2. Rendered textured planes (tests/render.py, ``planar=True``), seeds 0-4, SIFT matches of ``analyze``.

Error = max(rotation, signed translation direction) in degrees. "E ok" counts pairs whose E pose is
within 2 deg; "best H ok" pairs with an H solution within 2 deg; "E wrong branch" pairs where E picked
the other solution of the two-fold ambiguity (E within 2 deg of an H solution that is > 2 deg off).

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


def row(name: str, cases) -> str:
    n = planar = e_ok = h_ok = wrong = single = agree = from_h = 0
    e_errors, h_errors = [], []
    for result, R_gt, t_gt in cases:
        n += 1
        planar += result.diagnosis.configuration == "planar"
        pose = result.pose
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
        near = [e for a, e in zip(pose.alternatives, errs, strict=True) if (a.angle_to_e_deg or 180) < 2]
        wrong += bool(near) and min(near) > 2
    return (
        f"| {name} | {n} | {planar} | {e_ok} | {np.median(e_errors):.2f} "
        f"| {h_ok} | {np.median(h_errors):.2f} | {single} | {agree} | {wrong} | {from_h} |"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=ROOT.parent / "shared" / "data")
    args = parser.parse_args()
    print(
        "| set | pairs | labelled planar | pose within 2 deg | median pose err (deg) | best H within 2 deg "
        "| median best-H err (deg) | one H solution | h_pose_agreement passed | E wrong branch "
        "| pose from H |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    print(row("chessboard (real, K known)", chessboard_cases(args.data)))
    print(row("rendered plane", rendered_cases()))


if __name__ == "__main__":
    main()
