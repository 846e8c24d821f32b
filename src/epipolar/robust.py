"""Deprecated: ``epipolar.robust`` moved to ``epipolar.estimation.estimators``.

Import from ``epipolar.estimation``. Kept for one release so existing imports keep working; it warns.
"""

import warnings

from epipolar.estimation.estimators import (  # noqa: F401
    FundamentalEstimate,
    PoseEstimate,
    estimate_fundamental,
    estimate_pose,
)

warnings.warn(
    "epipolar.robust is deprecated: import from epipolar.estimation instead",
    DeprecationWarning,
    stacklevel=2,
)
