"""The exception hierarchy.

Misuse raises (wrong shapes, non-finite numbers, unreadable files); degenerate data does not, it
returns a result whose diagnosis says why it cannot be trusted. Every error a user can see is an
``EpipolarError``; those about the caller's input are also ``ValueError`` so that generic code that
catches ``ValueError`` keeps working. Messages are one line: the argument, what was expected, what
was found.
"""

from __future__ import annotations


class EpipolarError(Exception):
    """Base class of every error raised by epipolar."""


class InputError(EpipolarError, ValueError):
    """An argument has the wrong type, shape, value or content."""


class ImageError(InputError):
    """An image is missing, unreadable, truncated, empty or too large."""


class CalibrationError(InputError):
    """A calibration file or camera is malformed or does not fit the images."""


class OptionError(InputError):
    """An option has an unknown name or an out-of-range value."""


class OutputError(EpipolarError):
    """An output file cannot be written (full disk, read-only folder); the previous file is kept."""


class BackendError(EpipolarError):
    """A third-party backend (OpenCV, PoseLib) failed in a way we could not turn into a result."""
