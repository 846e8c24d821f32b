"""Deprecated: ``epipolar.backends`` moved to ``epipolar.estimation.backends``.

Import from ``epipolar.estimation``. Kept for one release so existing imports keep working; it warns.
"""

import warnings

from epipolar.estimation.backends import BACKENDS, DEFAULT_BACKEND, Backend, RansacSettings, RawFit  # noqa: F401

warnings.warn(
    "epipolar.backends is deprecated: import from epipolar.estimation instead",
    DeprecationWarning,
    stacklevel=2,
)
