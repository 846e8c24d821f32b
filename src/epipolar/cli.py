"""The ``epipolar`` command.

Exit codes (docs/cli.md): 0 reliable geometry, 1 weak or unreliable geometry (the gate),
2 bad input or usage. Errors are one line on stderr; ``--debug`` shows the traceback.
"""

from __future__ import annotations

import functools
import json
import os
import sys
from enum import Enum
from pathlib import Path
from typing import Annotated

import typer
from rich.console import Console

from epipolar.backends import BACKENDS
from epipolar.config import PRESETS
from epipolar.errors import EpipolarError, InputError, OptionError
from epipolar.features import DETECTORS

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    help="Two-view geometry you can trust: F / E / H, pose, points and a verdict.",
)

# Choices come from the registries, never from a second list.
FeatureName = Enum("FeatureName", {name: name for name in DETECTORS}, type=str)
BackendName = Enum("BackendName", {name: name for name in BACKENDS}, type=str)
PresetName = Enum("PresetName", {name: name for name in PRESETS}, type=str)

_state = {"debug": False}
stderr = Console(stderr=True)

EXIT_RELIABLE, EXIT_GATE, EXIT_INPUT = 0, 1, 2


def _guarded(command):
    """Turn every error into one line on stderr and exit code 2 (traceback only with --debug)."""

    @functools.wraps(command)
    def wrapper(*args, **kwargs):
        try:
            return command(*args, **kwargs)
        except (typer.Exit, typer.Abort, SystemExit):
            raise
        except EpipolarError as exc:
            if _state["debug"]:
                raise
            stderr.print(f"[red]error:[/red] {exc}", highlight=False, soft_wrap=True)
            raise typer.Exit(EXIT_INPUT) from None
        except Exception as exc:  # a bug of ours: still one line, and a way to see more
            if _state["debug"]:
                raise
            stderr.print(
                f"[red]internal error:[/red] {type(exc).__name__}: {exc} (rerun with --debug)",
                highlight=False,
                soft_wrap=True,
            )
            raise typer.Exit(EXIT_INPUT) from None

    return wrapper


def _print_version(value: bool) -> None:
    if value:
        from epipolar import __version__

        typer.echo(f"epipolar {__version__}")
        raise typer.Exit()


@app.callback()
def _main(
    debug: Annotated[bool, typer.Option("--debug", help="Show tracebacks.")] = False,
    version: Annotated[
        bool, typer.Option("--version", callback=_print_version, is_eager=True, help="Print the version.")
    ] = False,
) -> None:
    _state["debug"] = debug


def _load_cameras(camera: Path | None, K: str | None, camera2: Path | None, K2: str | None):
    from epipolar.camera import Camera
    from epipolar.errors import InputError
    from epipolar.io.calibration import load_camera

    if camera is not None and K is not None:
        raise InputError("--camera, --K: give one or the other, not both")
    if camera2 is not None and K2 is not None:
        raise InputError("--camera2, --K2: give one or the other, not both")
    cam1 = load_camera(camera) if camera is not None else Camera.from_shorthand(K) if K else None
    cam2 = load_camera(camera2) if camera2 is not None else Camera.from_shorthand(K2) if K2 else None
    return cam1, cam2


# Option fields whose command-line flag has another name; errors name the flag the user typed.
_FLAG_OF_OPTION = {"threshold_px": "--threshold"}


def _as_cli_option_error(exc: OptionError) -> OptionError:
    name, _, rest = str(exc).partition(":")
    flag = _FLAG_OF_OPTION.get(name, "--" + name.replace("_", "-"))
    return OptionError(f"{flag}:{rest}")


def _check_writable(destination: str | None, flag: str) -> None:
    """Refuse an output path that cannot be written before doing any work."""
    if destination is None or destination == "-":
        return
    path = Path(destination)
    if path.is_dir():
        raise InputError(f"{flag}: expected a file path, got a directory: {path}")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise InputError(f"{flag}: folder does not exist: {parent}")
    if not os.access(parent, os.W_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise InputError(f"{flag}: cannot write {path}: permission denied")


def _write_json(payload: dict, destination: str) -> None:
    text = json.dumps(payload, indent=2, allow_nan=False)
    if destination == "-":
        sys.stdout.write(text + "\n")
        sys.stdout.flush()
        return
    try:
        Path(destination).write_text(text + "\n", encoding="utf-8")
    except OSError as exc:
        raise InputError(f"--json: cannot write {destination}: {exc.strerror or exc}") from None


@app.command()
@_guarded
def analyze(
    image1: Annotated[Path, typer.Argument(help="First image.", show_default=False)],
    image2: Annotated[Path, typer.Argument(help="Second image.", show_default=False)],
    camera: Annotated[
        Path | None,
        typer.Option(help="Calibration file of camera 1 (OpenCV YAML/XML, ROS camera_info, JSON)."),
    ] = None,
    K: Annotated[str | None, typer.Option("--K", help="Camera 1 intrinsics 'fx,fy,cx,cy'.")] = None,
    camera2: Annotated[
        Path | None, typer.Option(help="Calibration file of camera 2 (default: camera 1).")
    ] = None,
    K2: Annotated[str | None, typer.Option("--K2", help="Camera 2 intrinsics 'fx,fy,cx,cy'.")] = None,
    features: Annotated[FeatureName | None, typer.Option(help="Detector.")] = None,
    max_features: Annotated[int | None, typer.Option(help="Feature budget per image.")] = None,
    max_image_side: Annotated[
        int | None, typer.Option(help="Detect on images downscaled to this longer side (px).")
    ] = None,
    ratio: Annotated[float | None, typer.Option(help="Lowe ratio-test bound (default 0.8).")] = None,
    cross_check: Annotated[bool, typer.Option(help="Keep only mutual nearest-neighbour matches.")] = False,
    top_k: Annotated[int | None, typer.Option(help="Keep at most K best matches before RANSAC.")] = None,
    threshold: Annotated[float | None, typer.Option(help="Inlier threshold, px.")] = None,
    backend: Annotated[BackendName | None, typer.Option(help="Robust estimator.")] = None,
    preset: Annotated[PresetName | None, typer.Option(help="Named option preset.")] = None,
    seed: Annotated[int | None, typer.Option(help="RANSAC seed.")] = None,
    json_out: Annotated[
        str | None, typer.Option("--json", help="Write JSON to this file ('-' = stdout).")
    ] = None,
    matrices: Annotated[bool, typer.Option(help="Include F, E, H, R, t in the JSON.")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No summary.")] = False,
) -> None:
    """Match two images, estimate F / E / H and the pose, and judge whether to trust them.

    Exit code 0: reliable; 1: weak or unreliable geometry; 2: bad input.
    """
    from epipolar.summary import print_summary
    from epipolar.twoview import analyze as run

    _check_writable(json_out, "--json")
    cam1, cam2 = _load_cameras(camera, K, camera2, K2)
    overrides = {
        "features": None if features is None else features.value,
        "max_features": max_features,
        "max_image_side": max_image_side,
        "ratio": ratio,
        "cross_check": cross_check or None,
        "top_k": top_k,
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
        raise _as_cli_option_error(exc) from None
    if json_out is not None:
        _write_json(result.to_dict(include_matrices=matrices), json_out)
    if not quiet:
        # Keep stdout clean for JSON when it goes there.
        print_summary(result, stderr if json_out == "-" else Console())
    raise typer.Exit(EXIT_RELIABLE if result.verdict == "reliable" else EXIT_GATE)


@app.command()
@_guarded
def demo(
    output: Annotated[Path, typer.Option("--output", "-o", help="Folder for the demo's outputs.")] = Path(
        "demo-output"
    ),
) -> None:
    """Analyze scikit-image's Motorcycle stereo pair and check the result against its known answer."""
    from epipolar.demo import run_demo

    ok = run_demo(output, Console())
    raise typer.Exit(EXIT_RELIABLE if ok else EXIT_GATE)


def main() -> None:
    """Console-script entry point."""
    app()


if __name__ == "__main__":
    main()
