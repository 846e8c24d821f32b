"""Deprecated: ``epipolar.estimate`` moved to ``epipolar.estimation.fits``.

Import from ``epipolar.estimation``. Kept for one release so existing imports keep working; it warns.
"""

import warnings

from epipolar.estimation.fits import (  # noqa: F401
    H_THRESHOLD_FACTOR,
    MIN_POINTS,
    failed_fit,
    fit_essential,
    fit_fundamental,
    fit_homography,
    get_backend,
)

warnings.warn(
    "epipolar.estimate is deprecated: import from epipolar.estimation instead",
    DeprecationWarning,
    stacklevel=2,
)
