"""Benchmark metrics (pose AUC) shared by benchmarks/ scripts and tests."""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np


def pose_auc(errors_deg: Iterable[float], thresholds_deg: Sequence[float] = (5.0, 10.0, 20.0)) -> list[float]:
    """Area under the recall-vs-error curve up to each threshold, in percent (SuperGlue protocol).

    Args:
        errors_deg: (N,) pose errors in degrees (``max(rotation, translation)``); a failed pair should be
            given a large error (e.g. 180), never dropped.
        thresholds_deg: the curve is integrated from 0 to each of these.

    Returns:
        One AUC in [0, 100] per threshold.
    """
    errors = np.sort(np.asarray(list(errors_deg), dtype=np.float64))
    if errors.size == 0:
        return [0.0 for _ in thresholds_deg]
    recall = np.arange(1, errors.size + 1) / errors.size
    errors = np.concatenate([[0.0], errors])
    recall = np.concatenate([[0.0], recall])
    out = []
    for threshold in thresholds_deg:
        last = int(np.searchsorted(errors, threshold))
        x = np.concatenate([errors[:last], [threshold]])
        y = np.concatenate([recall[:last], [recall[last - 1]]])
        out.append(float(np.trapezoid(y, x) / threshold * 100.0))
    return out
