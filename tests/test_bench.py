import numpy as np
import pytest

from epipolar.bench.metrics import pose_auc


def test_perfect_and_failed_pairs():
    assert pose_auc([0.0, 0.0], [5]) == [pytest.approx(100.0)]
    assert pose_auc([180.0, 90.0], [5, 10]) == [0.0, 0.0]
    assert pose_auc([], [5]) == [0.0]


def test_uniform_errors_give_the_area_of_a_ramp():
    # Errors spread uniformly on [0, 10]: recall(e) = e / 10, so AUC@10 = 50 % and AUC@5 = 25 %.
    errors = np.linspace(0, 10, 10001)[1:]
    auc5, auc10 = pose_auc(errors, [5, 10])
    assert auc5 == pytest.approx(25.0, abs=0.05) and auc10 == pytest.approx(50.0, abs=0.05)


def test_half_exact_half_failed():
    assert pose_auc([0.0, 0.0, 180.0, 180.0], [5])[0] == pytest.approx(50.0)
