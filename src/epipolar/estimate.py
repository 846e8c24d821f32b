"""Deprecated: ``epipolar.estimate`` moved to ``epipolar.estimation.fits``.

Import from ``epipolar.estimation``. Kept for one release so existing imports keep working; it warns.
"""

import warnings

from epipolar.estimation import fits as _fits

H_THRESHOLD_FACTOR, MIN_POINTS, failed_fit = _fits.H_THRESHOLD_FACTOR, _fits.MIN_POINTS, _fits.failed_fit
fit_essential, fit_fundamental = _fits.fit_essential, _fits.fit_fundamental
fit_homography, get_backend = _fits.fit_homography, _fits.get_backend

warnings.warn(
    "epipolar.estimate is deprecated: import from epipolar.estimation instead",
    DeprecationWarning,
    stacklevel=2,
)
