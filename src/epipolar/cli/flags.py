"""The flags several commands share, declared once: camera, pixel limit, quiet, and the analysis flags.

A command takes the analysis flags with ``@with_analysis_flags()`` and receives the ``AnalyzeOptions``
they ask for; the others are ``Annotated`` types used as parameter annotations.
"""

from __future__ import annotations

import functools
import inspect
from enum import Enum
from pathlib import Path
from typing import Annotated, Any

import typer

from epipolar.config import PRESETS
from epipolar.estimation.backends import BACKENDS
from epipolar.features import DETECTORS

# Choices come from the registries, never from a second list.
FeatureName = Enum("FeatureName", {name: name for name in DETECTORS}, type=str)
BackendName = Enum("BackendName", {name: name for name in BACKENDS}, type=str)
PresetName = Enum("PresetName", {name: name for name in PRESETS}, type=str)

# Camera options shared by every command that takes a pair of images.
Image1 = Annotated[Path, typer.Argument(help="First image.", show_default=False)]
Image2 = Annotated[Path, typer.Argument(help="Second image.", show_default=False)]
CameraOption = Annotated[
    Path | None,
    typer.Option(
        "--camera",
        help="Calibration file of camera 1 (formats: docs/cli.md); FILE#name picks one camera of a file.",
    ),
]
KOption = Annotated[
    str | None, typer.Option("--K", help="Camera 1 intrinsics 'fx,fy,cx,cy', 9 numbers of K or 12 of P.")
]
Camera2Option = Annotated[
    Path | None,
    typer.Option("--camera2", help="Calibration file of camera 2, e.g. rig.yaml#right (default: camera 1)."),
]
K2Option = Annotated[str | None, typer.Option("--K2", help="Camera 2 intrinsics, as --K.")]
Mask1Option = Annotated[
    Path | None,
    typer.Option("--mask1", help="Feature mask of image 1 (an image of its size; non-zero = detect here)."),
]
Mask2Option = Annotated[
    Path | None,
    typer.Option("--mask2", help="Feature mask of image 2 (an image of its size; non-zero = detect here)."),
]
MaxPixelsOption = Annotated[
    int,
    typer.Option(
        "--max-pixels", min=1, help="Refuse images over this many pixels, from the header (default 100 MP)."
    ),
]

QuietOption = Annotated[bool, typer.Option("--quiet", "-q", help="No summary.")]
ScaleRigOption = Annotated[bool, typer.Option(help="Scale the rig to the images' resolution.")]

# Analysis options shared by analyze, report, batch and sequence (None: the preset's value).
FeaturesOption = Annotated[FeatureName | None, typer.Option(help="Detector.")]
MaxFeaturesOption = Annotated[int | None, typer.Option(help="Feature budget per image.")]
MaxSideOption = Annotated[
    int | None, typer.Option(help="Detect on images downscaled to this longer side (px).")
]
RatioOption = Annotated[float | None, typer.Option(help="Lowe ratio-test bound (default 0.8).")]
CrossCheckOption = Annotated[bool, typer.Option(help="Keep only mutual nearest-neighbour matches.")]
EscalateOption = Annotated[
    bool,
    typer.Option(
        "--escalate/--no-escalate",
        help="When the evidence is thin, look again at twice the working side and features.",
    ),
]
TopKOption = Annotated[int | None, typer.Option(help="Keep at most K best matches before RANSAC.")]
ThresholdOption = Annotated[float | None, typer.Option(help="Inlier threshold, px.")]
BackendOption = Annotated[BackendName | None, typer.Option(help="Robust estimator.")]
PresetOption = Annotated[PresetName | None, typer.Option(help="Named option preset.")]
SeedOption = Annotated[int | None, typer.Option(help="RANSAC seed.")]

#: The analysis flags, declared once: parameter name -> (AnalyzeOptions field, annotation, default).
#: ``preset`` is the base the other flags go on top of.
ANALYSIS_FLAGS: dict[str, tuple[str, Any, Any]] = {
    "features": ("features", FeaturesOption, None),
    "max_features": ("max_features", MaxFeaturesOption, None),
    "max_image_side": ("max_image_side", MaxSideOption, None),
    "ratio": ("ratio", RatioOption, None),
    "cross_check": ("cross_check", CrossCheckOption, False),
    "escalate": ("escalate", EscalateOption, True),
    "top_k": ("top_k", TopKOption, None),
    "threshold": ("threshold_px", ThresholdOption, None),
    "backend": ("backend", BackendOption, None),
    "preset": ("preset", PresetOption, None),
    "seed": ("seed", SeedOption, None),
}


def with_analysis_flags(*names: str):
    """Give a command the analysis flags (all of them, or those named) in place of its ``options``.

    The command declares a parameter ``options``; the flags take its place in the signature Typer
    reads, and the command is called with ``options`` = the ``AnalyzeOptions`` they ask for
    (``analysis_options``): a flag not given keeps the preset's value.
    """
    chosen = names or tuple(ANALYSIS_FLAGS)

    def options(**flags: Any):
        from epipolar.cli.common import analysis_options

        given = {ANALYSIS_FLAGS[name][0]: value for name, value in flags.items()}
        if given.get("cross_check") is False:
            given["cross_check"] = None  # the flag's absence: the preset's value
        if given.get("escalate") is True:
            given["escalate"] = None  # likewise: only --no-escalate changes the preset
        return analysis_options(given.pop("preset", None), **given)

    declared = {name: ANALYSIS_FLAGS[name][1:] for name in chosen}
    return _flag_group("options", declared, options)


#: The camera flags of a command that takes a pair of images.
CAMERA_FLAGS: dict[str, tuple[Any, Any]] = {
    "camera": (CameraOption, None),
    "K": (KOption, None),
    "camera2": (Camera2Option, None),
    "K2": (K2Option, None),
}


def with_camera_flags():
    """Give a command ``--camera``, ``--K``, ``--camera2``, ``--K2`` in place of its ``cameras``.

    The command is called with ``cameras`` = ``(camera1, camera2)`` (``Camera`` or None each) that
    the flags give (``cli.common.load_cameras``).
    """

    def cameras(camera, K, camera2, K2):
        from epipolar.cli.common import load_cameras

        return load_cameras(camera, K, camera2, K2)

    return _flag_group("cameras", CAMERA_FLAGS, cameras)


def _flag_group(target: str, declared: dict[str, tuple[Any, Any]], build):
    """A decorator putting the flags ``declared`` (name -> (annotation, default)) in place of the
    command's parameter ``target``, and calling the command with ``target=build(**flag values)``."""

    def decorate(command):
        signature = inspect.signature(command, eval_str=True)
        kind = inspect.Parameter.POSITIONAL_OR_KEYWORD  # Typer passes every parameter by name
        flags = [
            inspect.Parameter(name, kind, default=default, annotation=annotation)
            for name, (annotation, default) in declared.items()
        ]
        params = []
        for param in signature.parameters.values():
            params += flags if param.name == target else [param]

        @functools.wraps(command)
        def wrapper(*args, **kwargs):
            values = {name: kwargs.pop(name, default) for name, (_, default) in declared.items()}
            return command(*args, **{target: build(**values)}, **kwargs)

        wrapper.__signature__ = signature.replace(parameters=params)
        wrapper.__annotations__ = {p.name: p.annotation for p in params}
        if signature.return_annotation is not inspect.Signature.empty:
            wrapper.__annotations__["return"] = signature.return_annotation
        return wrapper

    return decorate
