"""Mutation fuzzing of the ``epipolar`` command line.

Real inputs (an image pair rendered from a scikit-image photograph, calibration files in every format
we read) are mutated — truncated, bytes flipped, headers corrupted, dimensions lied about, files swapped —
and each command is run on them, time-bounded. A case passes when the command either works (exit 0 or 1)
or fails the way DESIGN.md promises: exit code 2 and exactly one line on stderr, with no traceback and no
"internal error". Hangs are cases that exceed the time bound.

Cases run in one long-lived worker process (imports are paid once); a case that hangs gets the worker
killed and a fresh one started, so a hang is counted, never waited out.

    cases = generate_cases(folder, n=300, seed=0)
    outcomes = run_cases(cases, timeout_s=30)
    summarize(outcomes)  # {"cases": 300, "traceback": 0, "hang": 0, "bad_failure": 0, ...}
"""

from __future__ import annotations

import contextlib
import json
import multiprocessing
import os
import tempfile
import time
from collections import Counter
from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass
from pathlib import Path

import cv2
import numpy as np

#: Outcome kinds; only the first two are acceptable. DATA_LOSS: a batch run that lost or repeated a pair.
OK, CLEAN_ERROR, TRACEBACK, HANG, BAD_FAILURE = "ok", "clean_error", "traceback", "hang", "bad_failure"
DATA_LOSS = "data_loss"


@dataclass(frozen=True)
class Case:
    """One command line to run: ``epipolar <args>``; ``mutation`` says what was broken."""

    command: str
    mutation: str
    args: tuple[str, ...]
    #: For batch cases: the results file and the pair keys that must each have exactly one row.
    results: str | None = None
    expected_pairs: tuple[str, ...] = ()


@dataclass(frozen=True)
class Outcome:
    """What one case did. ``kind`` is one of OK, CLEAN_ERROR, TRACEBACK, HANG, BAD_FAILURE."""

    case: Case
    kind: str
    exit_code: int | None
    stderr: str
    seconds: float

    def to_dict(self) -> dict:
        return {**asdict(self), "case": asdict(self.case)}


# ---- seed inputs ---------------------------------------------------------------------------------------


def write_seed_inputs(folder: Path) -> dict[str, Path]:
    """Write the unbroken inputs the mutations start from; returns name -> path.

    Images: a 400x300 crop of scikit-image's astronaut and the same scene seen after a small rotation
    and shift (a real pair with matches), as PNG and JPEG. Calibration: one K in OpenCV YAML, JSON and
    ROS camera_info form, all valid for these images.
    """
    from skimage import data

    folder.mkdir(parents=True, exist_ok=True)
    rgb = data.astronaut()[40:340, 60:460]
    image1 = np.ascontiguousarray(rgb[:, :, ::-1])
    warp = cv2.getRotationMatrix2D((200.0, 150.0), 4.0, 1.02)
    warp[:, 2] += (9.0, -5.0)
    image2 = cv2.warpAffine(image1, warp, (400, 300), borderMode=cv2.BORDER_REFLECT)
    paths = {
        "image1.png": image1,
        "image2.png": image2,
        "image1.jpg": image1,
        "image2.jpg": image2,
    }
    out: dict[str, Path] = {}
    for name, image in paths.items():
        path = folder / name
        cv2.imwrite(str(path), image)
        out[name] = path
    fx, cx, cy = 420.0, 199.5, 149.5
    (folder / "camera.yaml").write_text(
        "%YAML:1.0\n---\nimage_width: 400\nimage_height: 300\n"
        "camera_matrix: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n"
        f"   data: [ {fx}, 0., {cx}, 0., {fx}, {cy}, 0., 0., 1. ]\n"
        "distortion_coefficients: !!opencv-matrix\n   rows: 1\n   cols: 5\n   dt: d\n"
        "   data: [ 0., 0., 0., 0., 0. ]\n"
    )
    (folder / "camera.json").write_text(
        json.dumps(
            {"K": [[fx, 0, cx], [0, fx, cy], [0, 0, 1]], "dist": [0, 0, 0, 0, 0], "image_size": [400, 300]}
        )
    )
    (folder / "camera_info.yaml").write_text(
        "image_width: 400\nimage_height: 300\ncamera_name: fuzz\n"
        "camera_matrix:\n  rows: 3\n  cols: 3\n"
        f"  data: [{fx}, 0, {cx}, 0, {fx}, {cy}, 0, 0, 1]\n"
        "distortion_model: plumb_bob\n"
        "distortion_coefficients:\n  rows: 1\n  cols: 5\n  data: [0, 0, 0, 0, 0]\n"
    )
    for name in ("camera.yaml", "camera.json", "camera_info.yaml"):
        out[name] = folder / name
    out.update(_write_stereo_seeds(folder, image1))
    out.update(_write_chessboard_seeds(folder))
    return out


def _write_stereo_seeds(folder: Path, image: np.ndarray) -> dict[str, Path]:
    """A rectified pair (the right view is the left shifted by 12 px) and its Middlebury calib.txt."""
    left = image
    right = np.ascontiguousarray(np.roll(image, -12, axis=1))
    cv2.imwrite(str(folder / "left.png"), left)
    cv2.imwrite(str(folder / "right.png"), right)
    (folder / "calib.txt").write_text(
        "cam0=[420 0 199.5; 0 420 149.5; 0 0 1]\ncam1=[420 0 199.5; 0 420 149.5; 0 0 1]\n"
        "doffs=0\nbaseline=100\nwidth=400\nheight=300\nndisp=32\nisint=0\nvmin=8\nvmax=16\n"
    )
    return {name: folder / name for name in ("left.png", "right.png", "calib.txt")}


def _write_chessboard_seeds(folder: Path) -> dict[str, Path]:
    """Four views of a 10x7-square chessboard (9x6 inner corners) under different homographies."""
    square = 24
    board = np.kron(
        (np.indices((7, 10)).sum(axis=0) % 2).astype(np.uint8), np.ones((square, square), np.uint8)
    )
    board = cv2.copyMakeBorder(board * 255, square, square, square, square, cv2.BORDER_CONSTANT, value=255)
    h, w = board.shape
    corners = np.float32([[0, 0], [w, 0], [w, h], [0, h]])
    views = {
        "board0.png": [[60, 40], [340, 55], [330, 260], [70, 250]],
        "board1.png": [[40, 70], [300, 30], [350, 240], [50, 270]],
        "board2.png": [[90, 30], [360, 80], [310, 280], [40, 230]],
        "board3.png": [[50, 50], [330, 40], [360, 250], [80, 270]],
    }
    out = {}
    for name, quad in views.items():
        H = cv2.getPerspectiveTransform(corners, np.float32(quad))
        view = cv2.warpPerspective(board, H, (400, 300), flags=cv2.INTER_AREA, borderValue=128)
        cv2.imwrite(str(folder / name), view)
        out[name] = folder / name
    return out


# ---- mutations -----------------------------------------------------------------------------------------


def _truncate(data: bytes, rng: np.random.Generator) -> bytes:
    return data[: int(rng.integers(0, max(1, len(data))))]


def _flip_bytes(data: bytes, rng: np.random.Generator) -> bytes:
    buffer = bytearray(data)
    for index in rng.integers(0, len(buffer), size=int(rng.integers(1, 32))):
        buffer[index] ^= int(rng.integers(1, 256))
    return bytes(buffer)


def _corrupt_header(data: bytes, rng: np.random.Generator) -> bytes:
    """Overwrite bytes among the first 64, where formats keep magic numbers, sizes and types."""
    buffer = bytearray(data)
    for index in rng.integers(0, min(64, len(buffer)), size=int(rng.integers(1, 8))):
        buffer[index] = int(rng.integers(0, 256))
    return bytes(buffer)


def _zero_run(data: bytes, rng: np.random.Generator) -> bytes:
    start = int(rng.integers(0, len(data)))
    length = int(rng.integers(1, max(2, len(data) // 4)))
    return data[:start] + bytes(min(length, len(data) - start)) + data[start + length :]


def _garbage(data: bytes, rng: np.random.Generator) -> bytes:
    return rng.integers(0, 256, size=int(rng.integers(0, 4096)), dtype=np.uint8).tobytes()


def _empty(data: bytes, rng: np.random.Generator) -> bytes:
    return b""


def _duplicate_chunk(data: bytes, rng: np.random.Generator) -> bytes:
    start = int(rng.integers(0, len(data)))
    end = min(len(data), start + int(rng.integers(1, 512)))
    return data[:end] + data[start:end] * int(rng.integers(1, 8)) + data[end:]


def _huge_png_dimensions(data: bytes, rng: np.random.Generator) -> bytes:
    """A PNG whose header claims a gigantic size (a decompression bomb); other files get flipped bytes."""
    if not data.startswith(b"\x89PNG"):
        return _flip_bytes(data, rng)
    width = int(rng.choice([0, 1, 65535, 200_000, 2**31 - 1]))
    height = int(rng.choice([0, 1, 65535, 200_000, 2**31 - 1]))
    return data[:16] + width.to_bytes(4, "big") + height.to_bytes(4, "big") + data[24:]


def _text_edit(data: bytes, rng: np.random.Generator) -> bytes:
    """Calibration-file edits: numbers replaced by odd values, keys renamed, lines dropped."""
    text = data.decode("utf-8", errors="replace")
    lines = text.splitlines()
    if not lines:
        return data
    choice = int(rng.integers(0, 4))
    index = int(rng.integers(0, len(lines)))
    odd = str(rng.choice(["-1", "0", "nan", "inf", "1e309", "-420", "'x'", "[]", "{}", "99999", "1e-30"]))
    if choice == 0:
        del lines[index]
    elif choice == 1:
        lines[index] = lines[index].replace(":", "_renamed:", 1)
    elif choice == 2:
        import re

        numbers = list(re.finditer(r"-?\d+(\.\d*)?", text))
        if numbers:
            hit = numbers[int(rng.integers(0, len(numbers)))]
            return (text[: hit.start()] + odd + text[hit.end() :]).encode()
    else:
        lines.insert(
            index, str(rng.choice(["!!python/object:os.system", "- - -", ": :", "{{{", "\t\tkey: [1,"]))
        )
    return "\n".join(lines).encode()


BINARY_MUTATIONS: dict[str, Callable[[bytes, np.random.Generator], bytes]] = {
    "truncate": _truncate,
    "flip_bytes": _flip_bytes,
    "corrupt_header": _corrupt_header,
    "zero_run": _zero_run,
    "garbage": _garbage,
    "empty": _empty,
    "duplicate_chunk": _duplicate_chunk,
    "huge_dimensions": _huge_png_dimensions,
}
TEXT_MUTATIONS = {**BINARY_MUTATIONS, "text_edit": _text_edit}


# ---- cases ---------------------------------------------------------------------------------------------


def _analyze_case(seeds: dict[str, Path], folder: Path, index: int, rng: np.random.Generator) -> Case:
    """Break one input of ``epipolar analyze IMG1 IMG2 [--camera CAL]`` in one way."""
    ext = str(rng.choice(["png", "jpg"]))
    image1, image2 = seeds[f"image1.{ext}"], seeds[f"image2.{ext}"]
    calibration = seeds[str(rng.choice(["camera.yaml", "camera.json", "camera_info.yaml"]))]
    target = str(rng.choice(["image1", "image2", "camera"]))
    structural = rng.random() < 0.15
    if structural:
        mutation, args = _structural_case(seeds, folder, index, rng, image1, image2, calibration)
        return Case("analyze", mutation, args)
    source = {"image1": image1, "image2": image2, "camera": calibration}[target]
    mutations = TEXT_MUTATIONS if target == "camera" else BINARY_MUTATIONS
    name = str(rng.choice(sorted(mutations)))
    broken = folder / f"case{index:05d}_{target}{source.suffix}"
    broken.write_bytes(mutations[name](source.read_bytes(), rng))
    paths = {"image1": image1, "image2": image2, "camera": calibration, target: broken}
    args = ("analyze", str(paths["image1"]), str(paths["image2"]), "--camera", str(paths["camera"]), "-q")
    return Case("analyze", f"{target}:{name}", args)


def _structural_case(seeds, folder, index, rng, image1, image2, calibration) -> tuple[str, tuple[str, ...]]:
    """Whole-file mistakes: swapped files, missing files, folders, wrong sizes, odd names."""
    kind = str(
        rng.choice(["swap_image_camera", "missing", "directory", "wrong_size", "odd_name", "same_file"])
    )
    args: tuple[str, ...]
    if kind == "swap_image_camera":
        args = ("analyze", str(calibration), str(image2), "--camera", str(image1), "-q")
    elif kind == "missing":
        args = ("analyze", str(folder / "does-not-exist.png"), str(image2), "-q")
    elif kind == "directory":
        args = ("analyze", str(folder), str(image2), "--camera", str(folder), "-q")
    elif kind == "wrong_size":
        small = folder / f"case{index:05d}_small.png"
        image = cv2.imread(str(image1))
        cv2.imwrite(str(small), image[: int(rng.integers(1, 299)), : int(rng.integers(1, 399))])
        args = ("analyze", str(small), str(image2), "--camera", str(calibration), "-q")
    elif kind == "odd_name":
        odd = folder / f"case{index:05d} <script>alert(1)<script> ü.png"
        odd.write_bytes(image1.read_bytes())
        args = ("analyze", str(odd), str(image2), "--camera", str(calibration), "-q")
    else:
        args = ("analyze", str(image1), str(image1), "--camera", str(calibration), "-q")
    return f"structural:{kind}", args


def _broken_copy(source: Path, folder: Path, index: int, label: str, rng: np.random.Generator, text: bool):
    """Write a mutated copy of ``source``; returns (path, mutation name)."""
    mutations = TEXT_MUTATIONS if text else BINARY_MUTATIONS
    name = str(rng.choice(sorted(mutations)))
    broken = folder / f"case{index:05d}_{label}{source.suffix}"
    broken.write_bytes(mutations[name](source.read_bytes(), rng))
    return broken, name


def _depth_case(seeds: dict[str, Path], folder: Path, index: int, rng: np.random.Generator) -> Case:
    """``epipolar depth LEFT RIGHT --rectified (--calib calib.txt | --focal F --baseline B) -o DIR``."""
    paths = {"left": seeds["left.png"], "right": seeds["right.png"], "calib": seeds["calib.txt"]}
    target = str(rng.choice(["left", "right", "calib", "swap", "unrectified", "numbers"]))
    out = folder / f"case{index:05d}_depth"
    if target in paths:
        paths[target], name = _broken_copy(paths[target], folder, index, target, rng, text=target == "calib")
        mutation = f"{target}:{name}"
    elif target == "swap":
        paths["left"], paths["calib"] = paths["calib"], paths["left"]
        mutation = "structural:swap_image_calib"
    elif target == "unrectified":
        paths["left"], paths["right"] = seeds["image1.png"], seeds["image2.png"]
        mutation = "structural:unrectified"
    else:
        focal = str(rng.choice(["0", "-420", "nan", "inf", "1e308", "abc", "420"]))
        baseline = str(rng.choice(["0", "-1", "nan", "1e-300", "0.1"]))
        args = ("depth", str(paths["left"]), str(paths["right"]), "--rectified", "--focal", focal)
        return Case("depth", "options:focal_baseline", (*args, "--baseline", baseline, "-o", str(out), "-q"))
    args = ("depth", str(paths["left"]), str(paths["right"]), "--rectified", "--calib", str(paths["calib"]))
    return Case("depth", mutation, (*args, "-o", str(out), "-q"))


def _calibrate_case(seeds: dict[str, Path], folder: Path, index: int, rng: np.random.Generator) -> Case:
    """``epipolar calibrate --board 9x6 --square S --left 'DIR/*.png' -o rig.yaml`` with one view broken."""
    views = folder / f"case{index:05d}_views"
    views.mkdir()
    boards = [seeds[f"board{k}.png"] for k in range(4)]
    broken_at = int(rng.integers(0, 4))
    mutation = "structural:board_size"
    board = "9x6"
    for k, source in enumerate(boards):
        target = views / source.name
        if k == broken_at and rng.random() < 0.8:
            broken, mutation = _broken_copy(source, folder, index, "board", rng, text=False)
            broken.replace(target)
        else:
            target.write_bytes(source.read_bytes())
    if mutation == "structural:board_size":
        board = str(rng.choice(["9x6", "9x6", "6x9", "7x7", "0x0", "9", "axb", "100x100"]))
    square = str(rng.choice(["0.025", "0.025", "0", "-1", "nan"]))
    args = ("calibrate", "--board", board, "--square", square, "--left", str(views / "*.png"))
    return Case("calibrate", mutation, (*args, "-o", str(views / "rig.yaml"), "-q"))


def _batch_case(seeds: dict[str, Path], folder: Path, index: int, rng: np.random.Generator) -> Case:
    """``epipolar batch PAIRS --images DIR -o results.jsonl``: a broken image or pair list among good ones.

    Whatever breaks, every listed pair must end with exactly one row (a result or its error):
    no pair lost, none duplicated.
    """
    images = folder / f"case{index:05d}_images"
    images.mkdir()
    names = ["a.png", "b.png", "c.jpg", "d.jpg"]
    sources = [seeds["image1.png"], seeds["image2.png"], seeds["image1.jpg"], seeds["image2.jpg"]]
    for name, source in zip(names, sources, strict=True):
        (images / name).write_bytes(source.read_bytes())
    pairs = ["a.png b.png", "c.jpg d.jpg", "a.png d.jpg", "b.png c.jpg"]
    target = str(rng.choice(["image", "image", "missing_image", "pairs_text"]))
    mutation = "structural:missing_image"
    if target == "image":
        victim = str(rng.choice(names))
        broken, name = _broken_copy(images / victim, folder, index, "batch", rng, text=False)
        broken.replace(images / victim)
        mutation = f"image:{name}"
    elif target == "missing_image":
        pairs.append("a.png does-not-exist.png")
    pair_file = folder / f"case{index:05d}_pairs.txt"
    pair_file.write_text("\n".join(pairs) + "\n")
    if target == "pairs_text":
        broken, name = _broken_copy(pair_file, folder, index, "pairs", rng, text=True)
        pair_file = broken
        mutation = f"pairs:{name}"
        pairs = []  # a broken list may fail as a whole (exit 2) or list other pairs: not checked
    results = folder / f"case{index:05d}_results.jsonl"
    args = (
        "batch",
        str(pair_file),
        "--images",
        str(images),
        "-o",
        str(results),
        "--K",
        "420,420,199.5,149.5",
    )
    return Case("batch", mutation, (*args, "--workers", "1", "-q"), str(results), tuple(pairs))


def lost_or_duplicated(case: Case) -> str | None:
    """For a batch case, what is wrong with its results file (None when every pair has one row)."""
    if case.results is None or not case.expected_pairs:
        return None
    path = Path(case.results)
    if not path.exists():
        return "no results file"
    keys = []
    for line in path.read_text(encoding="utf-8").splitlines():
        try:
            keys.append(json.loads(line)["pair"])
        except (ValueError, KeyError, TypeError):
            return f"unreadable row: {line[:80]!r}"
    counts = Counter(keys)
    lost = [key for key in case.expected_pairs if counts[key] == 0]
    twice = [key for key, n in counts.items() if n > 1]
    if lost or twice:
        return f"lost {lost}, duplicated {twice}"
    return None


#: Case builders per command; other commands add theirs here.
CASE_BUILDERS: dict[str, Callable[[dict[str, Path], Path, int, np.random.Generator], Case]] = {
    "analyze": _analyze_case,
    "batch": _batch_case,
    "calibrate": _calibrate_case,
    "depth": _depth_case,
}
#: Relative share of cases per command: a batch case starts a Dask cluster (seconds), so fewer.
CASE_WEIGHTS = {"analyze": 4, "batch": 1, "calibrate": 3, "depth": 3}


def generate_cases(folder: Path, n: int, seed: int = 0, commands: Iterable[str] | None = None) -> list[Case]:
    """Write ``n`` broken inputs under ``folder`` and return the command lines that use them."""
    chosen = sorted(CASE_BUILDERS) if commands is None else list(commands)
    unknown = [name for name in chosen if name not in CASE_BUILDERS]
    if unknown:
        raise ValueError(f"commands: unknown {unknown}; known: {sorted(CASE_BUILDERS)}")
    seeds = write_seed_inputs(folder / "seeds")
    rng = np.random.default_rng(seed)
    cycle = [name for name in chosen for _ in range(CASE_WEIGHTS.get(name, 1))]
    return [CASE_BUILDERS[cycle[i % len(cycle)]](seeds, folder, i, rng) for i in range(n)]


# ---- running -------------------------------------------------------------------------------------------


def classify(exit_code: int | None, stderr: str, uncaught: str | None) -> str:
    """OK for exit 0/1; CLEAN_ERROR for exit 2 with one line; else TRACEBACK or BAD_FAILURE."""
    if uncaught is not None or "Traceback" in stderr or "internal error" in stderr:
        return TRACEBACK
    if exit_code in (0, 1):
        return OK
    lines = [line for line in stderr.splitlines() if line.strip()]
    if exit_code == 2 and len(lines) == 1:
        return CLEAN_ERROR
    return BAD_FAILURE


def _worker(connection) -> None:
    """Run cases in-process, one at a time, as the console script would (CliRunner, real app)."""
    cv2.setNumThreads(1)
    from typer.testing import CliRunner

    from epipolar.cli import app

    runner = CliRunner()
    while True:
        args = connection.recv()
        if args is None:
            return
        # What C libraries (libpng, libjpeg, OpenCV) print goes to file descriptor 2, past CliRunner:
        # catch it too, since a user's terminal would show it.
        with tempfile.TemporaryFile() as native:
            with _redirect_fd(2, native.fileno()):
                result = runner.invoke(app, list(args))
            native_text = _read_back(native)
        uncaught = None
        if result.exception is not None and not isinstance(result.exception, SystemExit):
            uncaught = f"{type(result.exception).__name__}: {result.exception}"
        connection.send((result.exit_code, native_text + result.stderr, uncaught))


@contextlib.contextmanager
def _redirect_fd(fd: int, target: int):
    saved = os.dup(fd)
    os.dup2(target, fd)
    try:
        yield
    finally:
        os.dup2(saved, fd)
        os.close(saved)


def _read_back(handle) -> str:
    handle.seek(0)
    return handle.read().decode("utf-8", errors="replace")


class _Worker:
    def __init__(self) -> None:
        context = multiprocessing.get_context("spawn")
        self.connection, child = context.Pipe()
        # Not a daemon: batch cases start Dask worker processes, which a daemonic process may not.
        self.process = context.Process(target=_worker, args=(child,), daemon=False)
        self.process.start()

    def run(self, args: tuple[str, ...], timeout_s: float):
        self.connection.send(args)
        if not self.connection.poll(timeout_s):
            return None
        return self.connection.recv()

    def close(self, kill: bool = False) -> None:
        if kill or not self.process.is_alive():
            self.process.kill()
        else:
            self.connection.send(None)
        self.process.join(10)


def run_cases(
    cases: list[Case], timeout_s: float = 30.0, progress: Callable[[Outcome], None] | None = None
) -> list[Outcome]:
    """Run every case in a worker process; a case over ``timeout_s`` is a HANG and restarts the worker."""
    outcomes: list[Outcome] = []
    worker = _Worker()
    try:
        for case in cases:
            tic = time.perf_counter()
            try:
                answer = worker.run(case.args, timeout_s)
            except (EOFError, BrokenPipeError, ConnectionResetError):  # the worker died: a crash
                answer = (None, "worker process died", "crash")
            seconds = time.perf_counter() - tic
            if answer is None:
                worker.close(kill=True)
                worker = _Worker()
                outcome = Outcome(case, HANG, None, "", seconds)
            else:
                exit_code, stderr, uncaught = answer
                kind = classify(exit_code, stderr, uncaught)
                loss = lost_or_duplicated(case) if kind == OK else None
                if loss is not None:
                    kind, stderr = DATA_LOSS, f"{stderr}\n{loss}"
                outcome = Outcome(case, kind, exit_code, stderr, seconds)
                if uncaught == "crash":
                    worker.close(kill=True)
                    worker = _Worker()
            outcomes.append(outcome)
            if progress is not None:
                progress(outcome)
    finally:
        worker.close()
    return outcomes


def summarize(outcomes: list[Outcome]) -> dict:
    """Counts per outcome kind, per command and per mutation; the slowest case's seconds."""
    kinds = Counter(outcome.kind for outcome in outcomes)
    return {
        "cases": len(outcomes),
        **{kind: kinds.get(kind, 0) for kind in (OK, CLEAN_ERROR, TRACEBACK, HANG, BAD_FAILURE, DATA_LOSS)},
        "per_command": dict(Counter(outcome.case.command for outcome in outcomes)),
        "per_mutation": dict(Counter(outcome.case.mutation.split(":")[-1] for outcome in outcomes)),
        "slowest_s": max((outcome.seconds for outcome in outcomes), default=0.0),
    }
