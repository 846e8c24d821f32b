"""``epipolar report``: analyze a pair and write the self-contained HTML report (and PNG figures)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console

from epipolar.cli.common import (
    EXIT_GATE,
    EXIT_RELIABLE,
    BackendName,
    Camera2Option,
    CameraOption,
    FeatureName,
    K2Option,
    KOption,
    MaxPixelsOption,
    PresetName,
    app,
    as_cli_option_error,
    check_writable,
    guarded,
    load_cameras,
)
from epipolar.cli.outputs import FiguresOption, check_figures_dir, write_outputs
from epipolar.errors import OptionError


@app.command()
@guarded
def report(
    image1: Annotated[Path, typer.Argument(help="First image.", show_default=False)],
    image2: Annotated[Path, typer.Argument(help="Second image.", show_default=False)],
    output: Annotated[str, typer.Option("--output", "-o", help="The HTML file to write.")] = "report.html",
    camera: CameraOption = None,
    K: KOption = None,
    camera2: Camera2Option = None,
    K2: K2Option = None,
    features: Annotated[FeatureName | None, typer.Option(help="Detector.")] = None,
    max_features: Annotated[int | None, typer.Option(help="Feature budget per image.")] = None,
    max_image_side: Annotated[
        int | None, typer.Option(help="Detect on images downscaled to this longer side (px).")
    ] = None,
    threshold: Annotated[float | None, typer.Option(help="Inlier threshold, px.")] = None,
    backend: Annotated[BackendName | None, typer.Option(help="Robust estimator.")] = None,
    preset: Annotated[PresetName | None, typer.Option(help="Named option preset.")] = None,
    seed: Annotated[int | None, typer.Option(help="RANSAC seed.")] = None,
    figures: FiguresOption = None,
    max_pixels: MaxPixelsOption = 100_000_000,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No summary.")] = False,
) -> None:
    """Analyze two images and write one self-contained interactive HTML report.

    The report shows the verdict with its reasons, the checks and metrics, the pictures, an epipolar
    explorer (click a point, see its line in the other image) and a 3D view. It loads nothing from
    the network. Exit code 0: reliable; 1: weak or unreliable geometry; 2: bad input.
    """
    from epipolar.summary import print_summary
    from epipolar.twoview import analyze as run

    check_writable(output, "--output")
    check_figures_dir(figures)
    cam1, cam2 = load_cameras(camera, K, camera2, K2)
    overrides = {
        "features": None if features is None else features.value,
        "max_features": max_features,
        "max_image_side": max_image_side,
        "threshold_px": threshold,
        "backend": None if backend is None else backend.value,
        "seed": seed,
    }
    try:
        result = run(
            str(image1),
            str(image2),
            cam1,
            cam2,
            preset=None if preset is None else preset.value,
            **{k: v for k, v in overrides.items() if v is not None},
        )
    except OptionError as exc:
        raise as_cli_option_error(exc) from None
    console = Console()
    if not quiet:
        print_summary(result, console)
    write_outputs(result, image1, image2, output, figures, console)
    raise typer.Exit(EXIT_RELIABLE if result.verdict == "reliable" else EXIT_GATE)
