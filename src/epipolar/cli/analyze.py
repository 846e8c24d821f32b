"""``epipolar analyze`` and ``epipolar demo``."""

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
    stderr,
    write_json,
)
from epipolar.cli.outputs import FiguresOption, check_figures_dir, write_outputs


@app.command()
@guarded
def analyze(
    image1: Annotated[Path, typer.Argument(help="First image.", show_default=False)],
    image2: Annotated[Path, typer.Argument(help="Second image.", show_default=False)],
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
    json_out: Annotated[
        str | None, typer.Option("--json", help="Write JSON to this file ('-' = stdout).")
    ] = None,
    matrices: Annotated[bool, typer.Option(help="Include F, E, H, R, t in the JSON.")] = False,
    retry: Annotated[
        bool,
        typer.Option(help="When not reliable, retry once with the option change the failed checks suggest."),
    ] = False,
    max_pixels: MaxPixelsOption = 100_000_000,
    mask1: Mask1Option = None,
    mask2: Mask2Option = None,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No summary.")] = False,
    report: Annotated[str | None, typer.Option("--report", help="Also write the HTML report here.")] = None,
    figures: FiguresOption = None,
    matches_from: Annotated[
        Path | None,
        typer.Option(
            "--matches-from",
            help="Read this pair's matches from a COLMAP database (verified ones when present) "
            "instead of detecting.",
        ),
    ] = None,
) -> None:
    """Match two images, estimate F / E / H and the pose, and judge whether to trust them.

    Exit code 0: reliable; 1: weak or unreliable geometry; 2: bad input.
    """
    from epipolar.summary import print_summary
    from epipolar.twoview import analyze as run

    check_writable(json_out, "--json")
    check_writable(report, "--report", stdout_ok=False)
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
    matches = None
    if matches_from is not None:
        from epipolar.io.colmap_db import read_pair_matches

        matches = read_pair_matches(matches_from, str(image1), str(image2))
    result = run(
        str(image1),
        str(image2),
        cam1,
        cam2,
        options=options,
        retry=retry,
        matches=matches,
        mask1=mask1,
        mask2=mask2,
    )
    if json_out is not None:
        write_json(result.to_dict(include_matrices=matrices), json_out)
    if not quiet:
        # Keep stdout clean for JSON when it goes there.
        print_summary(result, stderr if json_out == "-" else Console())
    if report is not None or figures is not None:
        console = None if quiet else stderr if json_out == "-" else Console()
        write_outputs(result, image1, image2, report, figures, console)
    raise typer.Exit(EXIT_RELIABLE if result.verdict == "reliable" else EXIT_GATE)


@app.command()
@guarded
def demo(
    output: Annotated[Path, typer.Option("--output", "-o", help="Folder for the demo's outputs.")] = Path(
        "demo-output"
    ),
) -> None:
    """Analyze scikit-image's Motorcycle stereo pair and check the result against its known answer."""
    from epipolar.cli.files import check_output_folder
    from epipolar.demo import run_demo

    check_output_folder(output)
    ok = run_demo(output, Console())
    raise typer.Exit(EXIT_RELIABLE if ok else EXIT_GATE)
