"""A self-contained interactive HTML report of a two-view result, and the same pictures as PNG files.

One HTML file holds everything (images as data URIs, style and script inline) and makes no network
request: its Content-Security-Policy forbids any, and allows only the one script it ships, so text
from file names can never run. See :func:`build_report`.
"""

from epipolar.report.html import build_report, collect_figures, write_figures, write_report

__all__ = ["build_report", "collect_figures", "write_figures", "write_report"]
