"""Command lines over broken inputs, one builder per command, and the batch no-data-loss check."""

from __future__ import annotations

import json
from collections import Counter
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from fuzzing.mutations import BINARY_MUTATIONS, TEXT_MUTATIONS
from fuzzing.seeds import write_seed_inputs


@dataclass(frozen=True)
class Case:
    """One command line to run: ``epipolar <args>``; ``mutation`` says what was broken."""

    command: str
    mutation: str
    args: tuple[str, ...]
    #: For batch cases: the results file and the pair keys that must each have exactly one row.
    results: str | None = None
    expected_pairs: tuple[str, ...] = ()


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
