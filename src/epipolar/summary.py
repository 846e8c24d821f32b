"""Deprecated: ``epipolar.summary`` moved to ``epipolar.terminal`` (the terminal rendering of a result).

Kept for one release so existing imports keep working; it warns.
"""

import warnings

from epipolar.terminal import print_summary, render  # noqa: F401

warnings.warn(
    "epipolar.summary is deprecated: import from epipolar.terminal instead",
    DeprecationWarning,
    stacklevel=2,
)
