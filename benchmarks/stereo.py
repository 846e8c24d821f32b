"""Dense stereo on the rectified Middlebury pairs of ../shared/data/stereo: the guide's SGBM vs ours.

Compares, on the same images in the same run (interleaved, median of ``--repeats`` timed runs):
- the guide's recipe: ``StereoSGBM`` on the BGR images with minDisparity 0, numDisparities 128,
  block 5, P1 = 8*3*25, P2 = 32*3*25, disp12MaxDiff 1, uniqueness 10, speckle 100 / 2, MODE_SGBM_3WAY;
- ``epipolar.stereo.compute_disparity`` with its defaults (range from sparse matches, left padding,
  holes filled), timed from the images in memory to the float disparity, range estimation included.

Pairs: Middlebury 2014 Motorcycle (quarter), Middlebury 2006 Aloe (full). bad-2.0 counts GT-valid
pixels with error > 2 px or no value; density; EPE over pixels with a value.

    .venv/bin/python benchmarks/stereo.py [--data ../shared/data] [--repeats 7]

Prints two Markdown tables (the ones in docs/benchmarks.md): the disparity comparison, then the
calibration (OpenCV chessboard rig) and depth (Motorcycle with its calib.txt) targets.
Compare rows of one run, not across runs.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import cv2
import numpy as np

from epipolar.bench.stereo import aloe_full, disparity_metrics, motorcycle_quarter
from epipolar.stereo import compute_disparity

DEFAULT_DATA = Path(__file__).resolve().parents[1].parent / "shared" / "data"


def guide_sgbm(left: np.ndarray, right: np.ndarray) -> np.ndarray:
    """The guide's SGBM recipe; float32 px, NaN where OpenCV gives no value."""
    block, channels = 5, 3
    matcher = cv2.StereoSGBM_create(
        minDisparity=0,
        numDisparities=128,
        blockSize=block,
        P1=8 * channels * block * block,
        P2=32 * channels * block * block,
        disp12MaxDiff=1,
        uniquenessRatio=10,
        speckleWindowSize=100,
        speckleRange=2,
        mode=cv2.STEREO_SGBM_MODE_SGBM_3WAY,
    )
    raw = matcher.compute(left, right)
    disparity = raw.astype(np.float32) / 16.0
    disparity[raw < 0] = np.nan
    return disparity


def ours(left: np.ndarray, right: np.ndarray) -> np.ndarray:
    return compute_disparity(left, right).disparity


METHODS = {"guide's SGBM (0-128, block 5, 3-way)": guide_sgbm, "epipolar (defaults)": ours}


def run(data: Path, repeats: int) -> list[dict]:
    rows = []
    for pair in (motorcycle_quarter(data), aloe_full(data)):
        times: dict[str, list[float]] = {name: [] for name in METHODS}
        outputs: dict[str, np.ndarray] = {}
        for _ in range(repeats + 1):  # the first round warms up and is not timed
            for name, method in METHODS.items():
                start = time.perf_counter()
                outputs[name] = method(pair.left, pair.right)
                times[name].append(time.perf_counter() - start)
        guide_ms = 1000 * statistics.median(times[next(iter(METHODS))][1:])
        guide_bad = None
        for name in METHODS:
            metrics = disparity_metrics(outputs[name], pair.gt)
            ms = 1000 * statistics.median(times[name][1:])
            guide_bad = metrics["bad"] if guide_bad is None else guide_bad
            rows.append(
                {
                    "pair": pair.name,
                    "method": name,
                    **metrics,
                    "ms": ms,
                    "bad_ratio": metrics["bad"] / guide_bad,
                    "time_ratio": ms / guide_ms,
                }
            )
    return rows


def table(rows: list[dict]) -> str:
    lines = [
        "| pair | method | bad-2.0 % | density % | EPE px | ms | bad vs guide | time vs guide |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['pair']} | {r['method']} | {r['bad']:.1f} | {r['density']:.1f} | {r['epe']:.2f} "
            f"| {r['ms']:.0f} | {r['bad_ratio']:.2f}x | {r['time_ratio']:.2f}x |"
        )
    return "\n".join(lines)


def calibration_and_depth(data: Path) -> str:
    """The other stereo targets: the OpenCV chessboard rig (RMS, left K against the shipped
    left_intrinsics.yml, corner |dy| after rectification) and Motorcycle's depth with its calib.txt."""
    import glob

    from epipolar.bench.stereo import rectified_corner_dy, relative_depth_error
    from epipolar.stereo.calibrate import Board, calibrate_stereo, detect_views

    folder = data / "calib" / "opencv_stereo_chessboard"
    board = Board(9, 6, 0.025)
    left = detect_views(sorted(glob.glob(str(folder / "left*.jpg"))), board)
    right = detect_views(sorted(glob.glob(str(folder / "right*.jpg"))), board)
    rig = calibrate_stereo(left, right)
    storage = cv2.FileStorage(str(folder / "left_intrinsics.yml"), cv2.FILE_STORAGE_READ)
    K_ref = storage.getNode("camera_matrix").mat()
    storage.release()
    K = rig.camera1.K
    k_error = max(abs(K[i, j] - K_ref[i, j]) / K_ref[i, j] for i, j in ((0, 0), (1, 1), (0, 2), (1, 2)))
    dy = rectified_corner_dy(rig, left, right)
    pair = motorcycle_quarter(data)
    relative = relative_depth_error(pair, compute_disparity(pair.left, pair.right).disparity)
    return "\n".join(
        [
            "| target | bound | measured |",
            "|---|---|---|",
            f"| chessboard rig: stereo RMS (px) | < 0.5 | {rig.rms:.3f} |",
            f"| chessboard rig: largest relative error of fx, fy, cx, cy vs left_intrinsics.yml | < 1 % "
            f"| {100 * k_error:.2f} % |",
            "| chessboard rig: median corner \\|dy\\| after rectification (px) | < 0.3 "
            f"| {np.median(dy):.3f} |",
            f"| Motorcycle with calib.txt: median relative depth error on GT-valid pixels | < 5 % "
            f"| {100 * float(np.nanmedian(relative)):.2f} % |",
        ]
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=DEFAULT_DATA)
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    print(table(run(args.data, args.repeats)))
    print()
    print(calibration_and_depth(args.data))


if __name__ == "__main__":
    main()
