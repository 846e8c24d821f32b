import pytest

from epipolar.config import PRESETS, AnalyzeOptions, DiagnosisOptions, make_options
from epipolar.errors import OptionError


def test_overrides_reach_both_option_records():
    opts = make_options(features="sift", min_inlier_ratio=0.3)
    assert opts.features == "sift" and opts.diagnosis.min_inlier_ratio == 0.3
    assert AnalyzeOptions().diagnosis == DiagnosisOptions()


def test_presets_and_overrides_combine():
    opts = make_options(preset="fast", threshold_px=2.0)
    assert opts.max_image_side == PRESETS["fast"].max_image_side and opts.threshold_px == 2.0


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"featurs": "orb"}, "did you mean features"),
        ({"threshold_px": 0}, "threshold_px"),
        ({"threshold_px": float("nan")}, "threshold_px"),
        ({"ratio": 1.5}, "ratio"),
        ({"max_features": 3}, "max_features"),
        ({"backend": "ransac"}, "backend"),
        ({"min_inlier_ratio": 2.0}, "min_inlier_ratio"),
        ({"min_inliers": -1}, "min_inliers"),
        ({"confidence": 1.0}, "confidence"),
        ({"seed": True}, "seed"),
    ],
)
def test_bad_options_name_themselves(kwargs, message):
    with pytest.raises(OptionError, match=message):
        make_options(**kwargs)


def test_preset_and_options_together_is_an_error():
    with pytest.raises(OptionError, match="preset"):
        make_options(AnalyzeOptions(), preset="fast")
    with pytest.raises(OptionError, match="preset"):
        make_options(preset="slowest")


def test_numpy_numbers_are_accepted_and_stored_as_plain_python():
    import numpy as np

    opts = make_options(
        threshold_px=np.int64(2),
        max_features=np.int64(1000),
        confidence=np.float32(0.99),
        min_inliers=np.int32(20),
    )
    assert type(opts.threshold_px) is float and type(opts.max_features) is int
    assert type(opts.diagnosis.min_inliers) is int


@pytest.mark.parametrize(
    "kwargs", [{"threshold_px": True}, {"max_features": 1000.0}, {"cross_check": 1}, {"min_matches": 8.5}]
)
def test_bools_and_wrong_kinds_of_numbers_are_refused(kwargs):
    with pytest.raises(OptionError, match=next(iter(kwargs))):
        make_options(**kwargs)


def test_default_backend_is_the_registry_default():
    from epipolar.estimation import DEFAULT_BACKEND

    assert AnalyzeOptions().backend == DEFAULT_BACKEND
