"""Effect of the optimal correction (``epipolar.correct_matches``) on triangulation error.

Protocol: synthetic scenes with exact ground truth (``epipolar.synthetic.make_scene``: 1024x768,
f = 800 px, 10 deg rotation, baseline 1, depths 4-12), 20 seeds x 300 points per noise level, the
ground-truth pose (so only triangulation differs). Each noisy match is triangulated linearly (DLT)
as given (the anchor) and after the correction under the true F. Reported: median and 90th
percentile of the 3D error relative to the point's depth, the share of points whose error dropped,
the mean pixel distance the correction moved a match (against the noise's own displacement), and the
cost per match of the correction beside the DLT triangulation's, timed in the same run.

    .venv/bin/python benchmarks/correct_matches.py
"""

from __future__ import annotations

import time

import numpy as np

import epipolar
from epipolar.geometry import triangulate
from epipolar.synthetic import make_scene

NOISE_PX = (0.25, 0.5, 1.0, 2.0, 4.0)
SEEDS = range(20)


def _normalized(K: np.ndarray, pts: np.ndarray) -> np.ndarray:
    return (pts - K[:2, 2]) / np.diag(K)[:2]


def run(noise: float) -> dict[str, float]:
    linear, corrected, moved, displaced, seconds, dlt_seconds = [], [], [], [], 0.0, 0.0
    for seed in SEEDS:
        clean = make_scene(seed, n_points=300)
        noisy = make_scene(seed, n_points=300, noise_px=noise)
        K1, K2, R, t = noisy.K1, noisy.K2, noisy.R, noisy.t * noisy.baseline
        depth = noisy.points3d[:, 2]
        tic = time.perf_counter()
        X = triangulate(R, t, _normalized(K1, noisy.pts1), _normalized(K2, noisy.pts2))
        dlt_seconds += time.perf_counter() - tic
        linear.append(np.linalg.norm(X - noisy.points3d, axis=1) / depth)
        tic = time.perf_counter()
        c1, c2 = epipolar.correct_matches(noisy.F, noisy.pts1, noisy.pts2)
        seconds += time.perf_counter() - tic
        Xc = triangulate(R, t, _normalized(K1, c1), _normalized(K2, c2))
        corrected.append(np.linalg.norm(Xc - noisy.points3d, axis=1) / depth)
        moved.append(
            np.hypot(np.linalg.norm(c1 - noisy.pts1, axis=1), np.linalg.norm(c2 - noisy.pts2, axis=1))
        )
        displaced.append(
            np.hypot(
                np.linalg.norm(clean.pts1 - noisy.pts1, axis=1),
                np.linalg.norm(clean.pts2 - noisy.pts2, axis=1),
            )
        )
    lin, cor = np.concatenate(linear), np.concatenate(corrected)
    return {
        "lin_med": 100 * np.median(lin),
        "lin_p90": 100 * np.percentile(lin, 90),
        "cor_med": 100 * np.median(cor),
        "cor_p90": 100 * np.percentile(cor, 90),
        "better": 100 * np.mean(cor < lin),
        "moved": float(np.mean(np.concatenate(moved))),
        "noise": float(np.mean(np.concatenate(displaced))),
        "us": 1e6 * seconds / lin.size,
        "dlt_us": 1e6 * dlt_seconds / lin.size,
    }


def main() -> None:
    print(
        "| noise (px) | linear: median / p90 rel. 3D error (%) | corrected: median / p90 (%) "
        "| points improved (%) | mean correction (px) | mean noise displacement (px) "
        "| correction us / match (DLT us / match, the anchor) |"
    )
    print("|---|---|---|---|---|---|---|")
    for noise in NOISE_PX:
        r = run(noise)
        print(
            f"| {noise:g} | {r['lin_med']:.3f} / {r['lin_p90']:.3f} "
            f"| {r['cor_med']:.3f} / {r['cor_p90']:.3f} "
            f"| {r['better']:.1f} | {r['moved']:.3f} | {r['noise']:.3f} | {r['us']:.1f} ({r['dlt_us']:.1f}) |"
        )


if __name__ == "__main__":
    main()
