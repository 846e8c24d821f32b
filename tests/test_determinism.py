"""Determinism: the same inputs and options give byte-identical JSON (timings excepted) in two processes."""

from __future__ import annotations

import json
import subprocess
import sys

import cv2
import pytest


def strip_timings(value):
    """Drop every wall-clock field ("timings", "seconds", "*_s") so the rest can be compared byte for byte."""
    if isinstance(value, dict):
        return {
            key: strip_timings(item)
            for key, item in value.items()
            if key not in ("timings", "seconds") and not key.endswith("_s")
        }
    if isinstance(value, list):
        return [strip_timings(item) for item in value]
    return value


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "epipolar", *args], capture_output=True, text=True, timeout=300, check=False
    )


@pytest.fixture(scope="module")
def motorcycle_files(tmp_path_factory, motorcycle):
    folder = tmp_path_factory.mktemp("pair")
    left, right = folder / "left.png", folder / "right.png"
    cv2.imwrite(str(left), motorcycle.left)
    cv2.imwrite(str(right), motorcycle.right)
    K = motorcycle.camera_left.K
    return left, right, f"{K[0, 0]},{K[1, 1]},{K[0, 2]},{K[1, 2]}"


@pytest.mark.parametrize("extra", [(), ("--features", "sift", "--backend", "opencv-usac-accurate")])
def test_analyze_json_is_identical_in_two_processes(tmp_path, motorcycle_files, extra):
    left, right, K = motorcycle_files
    texts = []
    for run in range(2):
        out = tmp_path / f"run{run}.json"
        done = run_cli(
            "analyze", str(left), str(right), "--K", K, "--matrices", "-q", "--json", str(out), *extra
        )
        assert done.returncode in (0, 1), done.stderr
        texts.append(json.dumps(strip_timings(json.loads(out.read_text())), sort_keys=True))
    assert texts[0] == texts[1]
    assert '"verdict"' in texts[0]


def test_depth_outputs_are_identical_in_two_processes(tmp_path, motorcycle_files, motorcycle):
    left, right, _ = motorcycle_files
    K = motorcycle.camera_left.K
    summaries, disparities = [], []
    for run in range(2):
        out = tmp_path / f"depth{run}"
        done = run_cli(
            "depth", str(left), str(right), "--rectified", "--focal", str(K[0, 0]), "--baseline", "0.193",
            "--doffs", str(motorcycle.camera_right.K[0, 2] - K[0, 2]), "-o", str(out), "-q",
        )  # fmt: skip
        assert done.returncode == 0, done.stderr
        summary = json.loads((out / "summary.json").read_text())
        summaries.append(json.dumps(strip_timings(summary), sort_keys=True))
        disparities.append((out / "disparity.pfm").read_bytes())
    assert summaries[0] == summaries[1]
    assert disparities[0] == disparities[1]


def test_batch_rows_are_identical_in_two_processes(tmp_path, motorcycle_files):
    left, right, K = motorcycle_files
    pairs = tmp_path / "pairs.txt"
    pairs.write_text(f"{left.name} {right.name}\n{right.name} {left.name}\n")
    runs = []
    for run in range(2):
        out = tmp_path / f"rows{run}.jsonl"
        done = run_cli(
            "batch", str(pairs), "--images", str(left.parent), "-o", str(out), "--K", K,
            "--cache", str(tmp_path / f"cache{run}"), "--workers", "1", "-q",
        )  # fmt: skip
        assert done.returncode == 0, done.stderr
        rows = [strip_timings(json.loads(line)) for line in out.read_text().splitlines()]
        runs.append(sorted(json.dumps(row, sort_keys=True) for row in rows))
    assert len(runs[0]) == 2
    assert runs[0] == runs[1]
