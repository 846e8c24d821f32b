"""``epipolar report``: analyze a pair and write the self-contained HTML report (and PNG figures)."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console

from epipolar.cli.common import (
    EXIT_GATE,
    EXIT_RELIABLE,
    BackendOption,
    Camera2Option,
    CameraOption,
    CrossCheckOption,
    FeaturesOption,
    K2Option,
    KOption,
    Mask1Option,
    Mask2Option,
    MaxFeaturesOption,
    MaxPixelsOption,
    MaxSideOption,
    PresetOption,
    RatioOption,
    SeedOption,
    ThresholdOption,
    TopKOption,
    analysis_options,
    app,
    check_writable,
    guarded,
    load_cameras,
)
from epipolar.cli.outputs import FiguresOption, check_figures_dir, write_outputs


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
    features: FeaturesOption = None,
    max_features: MaxFeaturesOption = None,
    max_image_side: MaxSideOption = None,
    ratio: RatioOption = None,
    cross_check: CrossCheckOption = False,
    top_k: TopKOption = None,
    threshold: ThresholdOption = None,
    backend: BackendOption = None,
    preset: PresetOption = None,
    seed: SeedOption = None,
    figures: FiguresOption = None,
    max_pixels: MaxPixelsOption = 100_000_000,
    mask1: Mask1Option = None,
    mask2: Mask2Option = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No summary.")] = False,
) -> None:
    """Analyze two images and write one self-contained interactive HTML report.

    The report shows the verdict with its reasons, the checks and metrics, the pictures, an epipolar
    explorer (click a point, see its line in the other image) and a 3D view. It loads nothing from
    the network. Exit code 0: reliable; 1: weak or unreliable geometry; 2: bad input.
    """
    from epipolar.summary import print_summary
    from epipolar.twoview import analyze as run

    check_writable(output, "--output", stdout_ok=False)
    check_figures_dir(figures)
    cam1, cam2 = load_cameras(camera, K, camera2, K2)
    options = analysis_options(
        preset,
        features=features,
        max_features=max_features,
        max_image_side=max_image_side,
        ratio=ratio,
        cross_check=cross_check or None,
        top_k=top_k,
        threshold_px=threshold,
        backend=backend,
        seed=seed,
    )
    result = run(str(image1), str(image2), cam1, cam2, options=options, mask1=mask1, mask2=mask2)
    console = Console()
    if not quiet:
        print_summary(result, console)
    write_outputs(result, image1, image2, output, figures, console)
    raise typer.Exit(EXIT_RELIABLE if result.verdict == "reliable" else EXIT_GATE)
