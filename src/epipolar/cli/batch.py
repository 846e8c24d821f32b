"""``epipolar batch`` (many pairs, resumable, on Dask) and ``epipolar sequence`` (VO initialization)."""

from __future__ import annotations

from enum import Enum
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    ProgressColumn,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)
from rich.table import Table
from rich.text import Text

from epipolar.cli.common import (
    EXIT_GATE,
    EXIT_RELIABLE,
    BackendOption,
    CameraOption,
    CrossCheckOption,
    FeaturesOption,
    KOption,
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
from epipolar.cli.files import check_output_folder
from epipolar.errors import InputError


class FailOn(str, Enum):
    """Which rows make ``batch`` exit 1 (the gate); every pair is run in any case."""

    never = "never"
    error = "error"
    unreliable = "unreliable"
    weak = "weak"


#: Rows that trip each gate: an error row, then increasingly strict verdicts (weak = analyze's gate).
_GATE = {
    "never": set(),
    "error": {None},
    "unreliable": {None, "unreliable"},
    "weak": {None, "unreliable", "weak"},
}

WorkersOption = Annotated[
    int | None,
    typer.Option(help="Worker processes of the embedded Dask cluster (default: the usable cores)."),
]
SchedulerOption = Annotated[
    str | None, typer.Option(help="Run on an existing Dask cluster, e.g. tcp://HOST:8786.")
]
QuietOption = Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar and no summary.")]


class _RateColumn(ProgressColumn):
    def render(self, task) -> Text:
        rate = task.finished_speed or task.speed or 0.0
        return Text(f"{rate:.2f} pairs/s")


def _progress(console: Console) -> Progress:
    return Progress(
        TextColumn("{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        _RateColumn(),
        TimeElapsedColumn(),
        TextColumn("ETA"),
        TimeRemainingColumn(),
        console=console,
        transient=False,
    )


class _Reporter:
    """Drives the progress bar from the runner's callbacks (a no-op with --quiet)."""

    def __init__(self, quiet: bool, label: str) -> None:
        self.progress = None if quiet else _progress(stderr)
        self.label = label
        self.task = None

    def __enter__(self) -> _Reporter:
        if self.progress is not None:
            self.progress.start()
        return self

    def __exit__(self, *exc: object) -> None:
        if self.progress is not None:
            self.progress.stop()

    def start(self, total: int) -> None:
        if self.progress is None:
            return
        if self.task is None:
            self.task = self.progress.add_task(self.label, total=total)
        else:  # sequence: one more round of pairs
            self.progress.update(self.task, total=self.progress.tasks[0].total + total)

    def row(self, row: dict[str, Any]) -> None:
        if self.progress is not None:
            self.progress.advance(self.task)


def print_summary(summary: dict[str, Any], console: Console) -> None:
    run = summary["run"]
    table = Table(title=f"results: {summary['pairs']} pairs", show_header=True)
    table.add_column("verdict")
    table.add_column("pairs", justify="right")
    for label in ("reliable", "weak", "unreliable", "error"):
        if label in summary["verdicts"]:
            table.add_row(label, str(summary["verdicts"][label]))
    console.print(table)
    console.print(
        f"this run: {run['ran']} pairs in {run['seconds']:.1f} s ({run['pairs_per_second']:.2f} pairs/s), "
        f"{run['skipped']} already done; images: {run['images']}, detected {run['detections']}, "
        f"cache hits {run['cache_hits']}",
        highlight=False,
    )
    if run["truncated"]:
        console.print(
            f"cut a torn last line ({run['truncated']} bytes) from the results file", highlight=False
        )
    if run["workers"]:
        peak = max(run["workers"].values())
        console.print(
            f"workers: {len(run['workers'])}, peak memory per worker {peak:.0f} MB", highlight=False
        )
    if summary["slowest"]:
        slow = ", ".join(f"{s['pair']} ({s['seconds']:.2f} s)" for s in summary["slowest"][:3])
        console.print(f"slowest: {slow}", highlight=False)
    for error in summary["errors"][:5]:
        console.print(
            f"[red]error[/red] {error['pair']}: {error['type']}: {error['message']}", highlight=False
        )
    if len(summary["errors"]) > 5:
        console.print(f"... and {len(summary['errors']) - 5} more error rows", highlight=False)


@app.command()
@guarded
def batch(
    pairs: Annotated[
        Path, typer.Argument(help="Pair list: 'name1 name2' lines (hloc) or a .csv.", show_default=False)
    ],
    images: Annotated[Path, typer.Option("--images", help="Folder the image names are relative to.")],
    output: Annotated[
        Path, typer.Option("--output", "-o", help="Results, one JSON line per pair (resumed).")
    ],
    camera: CameraOption = None,
    K: KOption = None,
    cameras: Annotated[
        Path | None,
        typer.Option("--cameras", help="YAML / JSON map 'image name: calibration file or {fx, fy, cx, cy}'."),
    ] = None,
    cache: Annotated[
        Path | None,
        typer.Option(help="Feature cache folder, shared by the workers (default: OUTPUT.features)."),
    ] = None,
    workers: WorkersOption = None,
    scheduler: SchedulerOption = None,
    parquet: Annotated[Path | None, typer.Option(help="Also export the results table as Parquet.")] = None,
    masks: Annotated[
        Path | None,
        typer.Option(
            help="Folder of feature masks: MASKS/<image stem>.png (non-zero = detect; absent = none)."
        ),
    ] = None,
    colmap: Annotated[
        Path | None,
        typer.Option(
            "--colmap", help="Also write a COLMAP database (keypoints, matches, verified geometries) here."
        ),
    ] = None,
    retry_errors: Annotated[bool, typer.Option(help="Run the pairs whose row is an error again.")] = False,
    fail_on: Annotated[FailOn, typer.Option(help="Rows that make the exit code 1.")] = FailOn.error,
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
    max_pixels: MaxPixelsOption = 100_000_000,
    quiet: QuietOption = False,
) -> None:
    """Analyze every pair of a list on a Dask cluster; resumable, one JSON line per pair.

    Exit code 0: every pair has a row and none trips --fail-on (default: an error row);
    1: some row does (--fail-on weak is analyze's gate); 2: bad input.
    """
    from epipolar.batch import CameraSet, export_parquet, iter_rows, load_camera_map, read_pairs, run_batch
    from epipolar.batch.results import light_row, summarize

    check_writable(str(output), "--output")
    check_writable(None if parquet is None else str(parquet), "--parquet")
    if colmap is not None and colmap.exists():
        raise InputError(f"--colmap: {colmap} exists; COLMAP databases are written new, remove it first")
    check_writable(None if colmap is None else str(colmap), "--colmap")
    if cameras is not None and (camera is not None or K is not None):
        raise InputError("--cameras, --camera / --K: give a camera map or one camera, not both")
    pair_list = read_pairs(pairs)
    if cameras is not None:
        camera_set = load_camera_map(cameras)
    else:
        camera_set = CameraSet(default=load_cameras(camera, K, None, None)[0])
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
    with _Reporter(quiet, "pairs") as reporter:
        stats = run_batch(
            pair_list,
            images,
            output,
            cameras=camera_set,
            options=options,
            cache_root=cache,
            workers=workers,
            scheduler=scheduler,
            retry_errors=retry_errors,
            on_start=reporter.start,
            on_row=reporter.row,
            masks=masks,
            keep_matches=colmap is not None,
        )
    wanted = {pair.key for pair in pair_list}
    if colmap is not None:
        _export_colmap(output, wanted, colmap, cache, options, camera_set, quiet)
    rows = [light_row(row) for row in iter_rows(output) if row["pair"] in wanted]
    if parquet is not None:
        export_parquet(rows, parquet)
    if not quiet:
        print_summary(summarize(rows, stats), Console())
    gate = _GATE[fail_on.value]
    tripped = any((row.get("verdict") if row.get("status") == "ok" else None) in gate for row in rows)
    raise typer.Exit(EXIT_GATE if tripped else EXIT_RELIABLE)


def _export_colmap(output: Path, wanted: set[str], db: Path, cache, options, camera_set, quiet: bool) -> None:
    from epipolar.batch import iter_rows
    from epipolar.batch.cache import FeatureSettings
    from epipolar.batch.colmap_export import export_colmap

    cache_root = cache if cache is not None else output.with_name(output.name + ".features")
    rows = (row for row in iter_rows(output) if row["pair"] in wanted)
    counts = export_colmap(rows, db, cache_root, FeatureSettings.from_options(options), camera_set)
    if not quiet:
        stderr.print(
            f"COLMAP database {db}: {counts['images']} images, {counts['pairs']} pairs, "
            f"{counts['verified']} verified, {counts['skipped']} rows without matches skipped"
        )


@app.command()
@guarded
def sequence(
    frames: Annotated[
        Path, typer.Argument(help="A folder of frames (sorted by name) or a video.", show_default=False)
    ],
    camera: CameraOption = None,
    K: KOption = None,
    json_out: Annotated[
        str | None, typer.Option("--json", help="Write the chosen pairs as JSON ('-' = stdout).")
    ] = None,
    work: Annotated[
        Path,
        typer.Option(help="Folder for the pair results, the feature cache and video frames (resumable)."),
    ] = Path("epipolar-sequence"),
    min_angle: Annotated[float, typer.Option(help="Required median triangulation angle, degrees.")] = 1.0,
    max_gap: Annotated[int, typer.Option(help="Try at most this many frames after each reference.")] = 10,
    every: Annotated[int, typer.Option(help="Use every N-th frame.")] = 1,
    workers: WorkersOption = None,
    scheduler: SchedulerOption = None,
    features: FeaturesOption = None,
    max_features: MaxFeaturesOption = None,
    max_image_side: MaxSideOption = None,
    threshold: ThresholdOption = None,
    backend: BackendOption = None,
    preset: PresetOption = None,
    seed: SeedOption = None,
    max_pixels: MaxPixelsOption = 100_000_000,
    quiet: QuietOption = False,
) -> None:
    """Pick VO / SLAM initialization pairs: for each reference frame, the first later frame whose
    geometry is reliable, neither planar nor panoramic, with enough parallax.

    Exit code 0: at least one pair found; 1: none; 2: bad input.
    """
    from epipolar.batch.sequence import select_initial_pairs

    check_writable(json_out, "--json")
    check_output_folder(work, "--work")
    if min_angle < 0:
        raise InputError(f"--min-angle: expected degrees >= 0, got {min_angle}")
    cam = load_cameras(camera, K, None, None)[0]
    options = analysis_options(
        preset,
        features=features,
        max_features=max_features,
        max_image_side=max_image_side,
        threshold_px=threshold,
        backend=backend,
        seed=seed,
    )
    with _Reporter(quiet or json_out == "-", "pairs") as reporter:
        chosen, without, stats = select_initial_pairs(
            frames,
            cam,
            work,
            options=options,
            max_gap=max_gap,
            min_angle_deg=min_angle,
            every=every,
            workers=workers,
            scheduler=scheduler,
            on_start=reporter.start,
            on_row=reporter.row,
        )
    payload = {
        "criteria": {
            "verdict": "reliable",
            "not_configurations": ["planar", "panoramic", "planar_or_panoramic"],
            "min_median_triangulation_angle_deg": min_angle,
            "max_gap": max_gap,
        },
        "chosen": chosen,
        "without_pair": without,
        "run": stats.to_dict(),
    }
    if json_out is not None:
        write_json(payload, json_out)
    if not quiet:
        console = stderr if json_out == "-" else Console()
        table = Table(title=f"initialization pairs: {len(chosen)} of {len(chosen) + len(without)} references")
        for column in ("reference", "frame", "gap", "median angle (deg)", "E inliers", "configuration"):
            table.add_column(
                column, justify="right" if column in ("gap", "median angle (deg)", "E inliers") else "left"
            )
        for entry in chosen:
            angle = entry["median_triangulation_angle_deg"]
            table.add_row(
                entry["reference"],
                entry["frame"],
                str(entry["gap"]),
                "-" if angle is None else f"{angle:.2f}",
                str(entry["num_inliers"]),
                entry["configuration"],
            )
        console.print(table)
        if without:
            console.print(
                f"no pair within {max_gap} frames for: {', '.join(without[:10])}"
                + (" ..." if len(without) > 10 else ""),
                highlight=False,
            )
        console.print(
            f"{stats.ran} pairs run, {stats.skipped} already done; frames detected {stats.detections}, "
            f"cache hits {stats.cache_hits}",
            highlight=False,
        )
    raise typer.Exit(EXIT_RELIABLE if chosen else EXIT_GATE)
