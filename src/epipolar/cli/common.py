"""What every ``epipolar`` sub-command shares: the Typer app, error handling, exit codes, camera options.

Exit codes (docs/cli.md): 0 reliable geometry, 1 weak or unreliable geometry (the gate),
2 bad input or usage. Errors are one line on stderr; ``--debug`` shows the traceback.
A command lives in its own module of this package, decorated with ``@app.command()`` and ``@guarded``,
and is registered by importing that module in ``epipolar/cli/__init__.py``.
"""

from __future__ import annotations

import functools
import json
import os
import sys
from enum import Enum
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from typer.core import TyperGroup

from epipolar.config import PRESETS
from epipolar.errors import EpipolarError, InputError, OptionError
from epipolar.estimation.backends import BACKENDS
from epipolar.features import DETECTORS


class _OneLineUsageErrors(TyperGroup):
    """Usage errors (unknown option, a value that is not a number, a missing argument) as one line.

    Typer draws them as a multi-line box; DESIGN.md promises one line on stderr and exit code 2 for
    every failure, so a pipeline's log stays greppable.
    """

    def main(self, *args: Any, standalone_mode: bool = True, **kwargs: Any) -> Any:
        if not standalone_mode:
            return super().main(*args, standalone_mode=False, **kwargs)
        try:
            code = super().main(*args, standalone_mode=False, **kwargs)
        except typer.Abort:
            stderr.print("[red]error:[/red] aborted", highlight=False)
            sys.exit(EXIT_INPUT)
        except typer.TyperException as exc:  # typer's own click: UsageError, BadParameter, ...
            command = getattr(getattr(exc, "ctx", None), "command_path", None) or "epipolar"
            message = " ".join(exc.format_message().split())
            if not message:  # no arguments at all: the help was printed, nothing else to say
                sys.exit(getattr(exc, "exit_code", EXIT_INPUT))
            stderr.print(
                f"[red]error:[/red] {message} (see '{command} --help')", highlight=False, soft_wrap=True
            )
            sys.exit(getattr(exc, "exit_code", EXIT_INPUT))
        sys.exit(code if isinstance(code, int) else EXIT_RELIABLE)


app = typer.Typer(
    cls=_OneLineUsageErrors,
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    help="Two-view geometry you can trust: F / E / H, pose, points and a verdict.",
)

# Choices come from the registries, never from a second list.
FeatureName = Enum("FeatureName", {name: name for name in DETECTORS}, type=str)
BackendName = Enum("BackendName", {name: name for name in BACKENDS}, type=str)
PresetName = Enum("PresetName", {name: name for name in PRESETS}, type=str)

state = {"debug": False}
stderr = Console(stderr=True)

EXIT_RELIABLE, EXIT_GATE, EXIT_INPUT = 0, 1, 2


def guarded(command):
    """Turn every error into one line on stderr and exit code 2 (traceback only with --debug).

    A command with a ``max_pixels`` parameter (``MaxPixelsOption``) runs inside
    ``io.images.pixel_limit(max_pixels)``: every image it opens is held to that limit.
    """

    @functools.wraps(command)
    def wrapper(*args, **kwargs):
        from epipolar.io.images import DEFAULT_MAX_PIXELS, pixel_limit

        try:
            with pixel_limit(kwargs.get("max_pixels") or DEFAULT_MAX_PIXELS):
                return command(*args, **kwargs)
        except (typer.Exit, typer.Abort, SystemExit):
            raise
        except EpipolarError as exc:
            if state["debug"]:
                raise
            stderr.print(f"[red]error:[/red] {exc}", highlight=False, soft_wrap=True)
            raise typer.Exit(EXIT_INPUT) from None
        except Exception as exc:  # a bug of ours: still one line, and a way to see more
            if state["debug"]:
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
    state["debug"] = debug


def load_cameras(camera: Path | None, K: str | None, camera2: Path | None, K2: str | None):
    """Cameras of ``--camera`` / ``--K`` and ``--camera2`` / ``--K2``. ``FILE#name`` names one camera
    of a multi-camera file (stereo YAML, Kalibr, KITTI, COLMAP, Middlebury); without it such a file is
    refused where it would be ambiguous, instead of using its first camera for both images."""
    from epipolar.camera import Camera
    from epipolar.errors import InputError

    if camera is not None and K is not None:
        raise InputError("--camera, --K: give one or the other, not both")
    if camera2 is not None and K2 is not None:
        raise InputError("--camera2, --K2: give one or the other, not both")
    if (camera2 is not None or K2 is not None) and camera is None and K is None:
        raise InputError("--camera2, --K2: camera 2 given without camera 1 (--camera or --K)")
    has_second = camera2 is not None or K2 is not None
    cam1 = _camera_of_file(camera, "--camera", has_second) if camera is not None else None
    cam2 = _camera_of_file(camera2, "--camera2", True) if camera2 is not None else None
    cam1 = Camera.from_shorthand(K) if K else cam1
    cam2 = Camera.from_shorthand(K2) if K2 else cam2
    return cam1, cam2


def _camera_of_file(spec: Path, flag: str, first_is_fine: bool):
    from epipolar.io.calibration import read_calibration, split_selector

    path, which = split_selector(spec)
    calib = read_calibration(path)
    if which is None and len(calib.cameras) > 1 and not (flag == "--camera" and first_is_fine):
        names = calib.names
        if flag == "--camera":
            hint = f"--camera {path}#{names[0]} for both images, or add --camera2 {path}#{names[1]}"
        else:
            hint = f"--camera2 {path}#{names[1]}"
        raise InputError(
            f"{flag}: {path} holds {len(names)} cameras ({', '.join(names)}): name one, e.g. {hint}"
        )
    return calib.camera(which)


# Option fields whose command-line flag has another name; errors name the flag the user typed.
_FLAG_OF_OPTION = {"threshold_px": "--threshold"}


def as_cli_option_error(exc: OptionError) -> OptionError:
    name, _, rest = str(exc).partition(":")
    flag = _FLAG_OF_OPTION.get(name, "--" + name.replace("_", "-"))
    return OptionError(f"{flag}:{rest}")


def analysis_options(preset: Enum | None, **flags: Any):
    """The ``AnalyzeOptions`` the analysis flags ask for: the preset with every flag given on top.

    ``flags`` are option fields (``threshold_px=...``) holding the parsed flag values; None (and the
    enum choices' values) mean "not given". An invalid value raises the error naming the flag.
    """
    from epipolar.config import make_options

    given = {k: (v.value if isinstance(v, Enum) else v) for k, v in flags.items() if v is not None}
    try:
        return make_options(preset=None if preset is None else preset.value, **given)
    except OptionError as exc:
        raise as_cli_option_error(exc) from None


def check_writable(destination: str | None, flag: str, stdout_ok: bool = True) -> None:
    """Refuse an output path that cannot be written before doing any work ('-' = stdout if allowed)."""
    if destination is None:
        return
    if destination == "-":
        if not stdout_ok:
            raise InputError(f"{flag}: expected a file path ('-' means standard output only for --json)")
        return
    path = Path(destination)
    if path.is_dir():
        raise InputError(f"{flag}: expected a file path, got a directory: {path}")
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise InputError(f"{flag}: folder does not exist: {parent}")
    if not os.access(parent, os.W_OK) or (path.exists() and not os.access(path, os.W_OK)):
        raise InputError(f"{flag}: cannot write {path}: permission denied")


def write_json(payload: dict, destination: str) -> None:
    text = json.dumps(payload, indent=2, allow_nan=False)
    if destination == "-":
        sys.stdout.write(text + "\n")
        sys.stdout.flush()
        return
    try:
        Path(destination).write_text(text + "\n", encoding="utf-8")
    except OSError as exc:
        raise InputError(f"--json: cannot write {destination}: {exc.strerror or exc}") from None


# Camera options shared by every command that takes a pair of images.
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
MaxPixelsOption = Annotated[
    int,
    typer.Option(
        "--max-pixels", min=1, help="Refuse images over this many pixels, from the header (default 100 MP)."
    ),
]

# Analysis options shared by analyze, report, batch and sequence (None: the preset's value).
FeaturesOption = Annotated[FeatureName | None, typer.Option(help="Detector.")]
MaxFeaturesOption = Annotated[int | None, typer.Option(help="Feature budget per image.")]
MaxSideOption = Annotated[
    int | None, typer.Option(help="Detect on images downscaled to this longer side (px).")
]
RatioOption = Annotated[float | None, typer.Option(help="Lowe ratio-test bound (default 0.8).")]
CrossCheckOption = Annotated[bool, typer.Option(help="Keep only mutual nearest-neighbour matches.")]
TopKOption = Annotated[int | None, typer.Option(help="Keep at most K best matches before RANSAC.")]
ThresholdOption = Annotated[float | None, typer.Option(help="Inlier threshold, px.")]
BackendOption = Annotated[BackendName | None, typer.Option(help="Robust estimator.")]
PresetOption = Annotated[PresetName | None, typer.Option(help="Named option preset.")]
SeedOption = Annotated[int | None, typer.Option(help="RANSAC seed.")]


Mask1Option = Annotated[
    Path | None,
    typer.Option("--mask1", help="Feature mask of image 1 (an image of its size; non-zero = detect here)."),
]
Mask2Option = Annotated[
    Path | None,
    typer.Option("--mask2", help="Feature mask of image 2 (an image of its size; non-zero = detect here)."),
]
