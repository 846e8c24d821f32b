"""Deprecated: ``epipolar.pose`` moved to ``epipolar.estimation.pose_recovery``.

Import from ``epipolar.estimation``. Kept for one release so existing imports keep working; it warns.
"""

import warnings

from epipolar.estimation.pose_recovery import recover_pose  # noqa: F401

warnings.warn(
    "epipolar.pose is deprecated: import from epipolar.estimation instead",
    DeprecationWarning,
    stacklevel=2,
)
