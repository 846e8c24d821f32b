"""``batch`` and ``sequence`` under faults, through the real command in a subprocess: a results file
that fills the disk, Ctrl-C (SIGINT to the process group, as a terminal sends it), a busy port 8787;
and pair lists as spreadsheets and editors write them."""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import cv2
import pytest

from epipolar.batch import read_rows

EPIPOLAR = shutil.which("epipolar", path=str(Path(sys.executable).parent)) or "epipolar"


@pytest.fixture(scope="module")
def views(tmp_path_factory, rendered_pair):
    """Twelve 400x300 views (the rendered pair and warped copies), names with spaces; the camera."""
    folder = tmp_path_factory.mktemp("views")
    base = [
        cv2.resize(i, (400, 300), interpolation=cv2.INTER_AREA)
        for i in (rendered_pair.image1, rendered_pair.image2)
    ]
    names = []
    for k in range(12):
        M = cv2.getRotationMatrix2D((200, 150), 0.6 * k - 3.0, 1.0)
        M[0, 2] += k - 6
        view = (
            base[k % 2]
            if k < 2
            else cv2.warpAffine(base[k % 2], M, (400, 300), borderMode=cv2.BORDER_REFLECT)
        )
        names.append(f"view {k:02d}.png")
        cv2.imwrite(str(folder / names[-1]), view)
    K = rendered_pair.K.copy()
    K[:2] *= 0.5
    shorthand = f"{K[0, 0]},{K[1, 1]},199.5,149.5"
    return folder, names, shorthand


def _pairs_file(path: Path, names: list[str]) -> list[str]:
    """All pairs as a tab-separated text list (the names hold spaces); returns the keys."""
    pairs = [(names[i], names[j]) for i in range(len(names)) for j in range(i + 1, len(names))]
    path.write_text("".join(f"{a}\t{b}\n" for a, b in pairs))
    return [f"{a}\t{b}" for a, b in pairs]


def _env(tmp: Path) -> dict:
    tmp.mkdir(exist_ok=True)
    return dict(os.environ, COLUMNS="160", TMPDIR=str(tmp))


def _run(*args, env=None):
    return subprocess.run([EPIPOLAR, *map(str, args)], capture_output=True, text=True, env=env, timeout=300)


def _interrupt_after(args, results: Path, rows: int, env) -> subprocess.CompletedProcess:
    """Start the command, send SIGINT to its process group once ``rows`` rows are saved."""
    proc = subprocess.Popen(
        [EPIPOLAR, *map(str, args)],
        start_new_session=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    deadline = time.monotonic() + 240
    while time.monotonic() < deadline and (not results.exists() or results.read_bytes().count(b"\n") < rows):
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


def test_ctrl_c_on_batch_saves_rows_and_resumes(tmp_path, views):
    folder, names, K = views
    keys = _pairs_file(tmp_path / "pairs.txt", names)
    out = tmp_path / "out.jsonl"
    args = ["batch", tmp_path / "pairs.txt", "--images", folder, "-o", out, "--K", K, "--workers", "2", "-q"]
    env = _env(tmp_path / "tmp")
    proc = _interrupt_after(args, out, 4, env)
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 130, proc.stderr
    assert len(lines) == 1 and lines[0].startswith("interrupted: ") and "Traceback" not in proc.stderr
    saved = len(read_rows(out))
    assert 4 <= saved < len(keys), "the interrupt should land mid-run"
    assert lines[0] == f"interrupted: {saved} rows saved in {out}; rerun the same command to resume"
    assert list((tmp_path / "tmp").iterdir()) == []  # no dask-scratch-space, no lock files left
    resumed = _run(*args, env=env)
    assert resumed.returncode == 0, resumed.stderr
    assert sorted(r["pair"] for r in read_rows(out)) == sorted(keys)  # every pair exactly once


def test_ctrl_c_on_sequence(tmp_path, views):
    folder, _, K = views
    work = tmp_path / "work"
    args = ["sequence", folder, "--K", K, "--work", work, "--workers", "1", "--max-gap", "11", "-q"]
    args += ["--min-angle", "90"]  # never satisfied: every gap is tried, so there is time to interrupt
    proc = _interrupt_after(args, work / "pairs.jsonl", 3, _env(tmp_path / "tmp"))
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 130 and len(lines) == 1, proc.stderr
    assert lines[0].endswith("; rerun the same command to resume") and lines[0].startswith("interrupted: ")
    assert list((tmp_path / "tmp").iterdir()) == []


def test_a_busy_port_8787_prints_nothing(tmp_path, views):
    folder, names, K = views
    _pairs_file(tmp_path / "pairs.txt", names[:3])
    with contextlib.closing(socket.socket()) as busy:
        with contextlib.suppress(OSError):  # already taken by someone else: busy either way
            busy.bind(("", 8787))
            busy.listen()
        proc = _run("batch", tmp_path / "pairs.txt", "--images", folder, "-o", tmp_path / "o.jsonl",
                    "--K", K, "--workers", "1", "-q")  # fmt: skip
    assert proc.returncode == 0 and proc.stderr == "", proc.stderr


@pytest.fixture
def small_disk(tmp_path):
    disk = tmp_path / "disk"
    disk.mkdir()
    mounted = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=60k", "tmpfs", str(disk)], capture_output=True
    )
    if mounted.returncode != 0:
        pytest.skip("cannot mount a tmpfs here (needs root)")
    yield disk
    subprocess.run(["umount", "-l", str(disk)], capture_output=True)


def test_a_results_file_that_fills_the_disk(tmp_path, views, small_disk):
    folder, names, K = views
    keys = _pairs_file(tmp_path / "pairs.txt", names)
    out = small_disk / "out.jsonl"
    args = ["batch", tmp_path / "pairs.txt", "--images", folder, "-o", out, "--K", K, "--workers", "1"]
    args += ["-q", "--cache", tmp_path / "cache"]
    proc = _run(*args)
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(lines) == 1, proc.stderr
    saved = len(read_rows(out))
    assert 0 < saved < len(keys)
    assert lines[0] == (
        f"error: --output: cannot write {out}: no space left on device; {saved} rows saved, "
        "rerun the same command to resume"
    )
    assert out.read_bytes().endswith(b"\n")  # the row that did not fit was cut, not left torn
    remount = subprocess.run(["mount", "-o", "remount,size=4m", str(small_disk)], capture_output=True)
    assert remount.returncode == 0, remount.stderr
    resumed = _run(*args[:-3], "--cache", tmp_path / "cache")
    assert resumed.returncode == 0, resumed.stderr
    assert sorted(r["pair"] for r in read_rows(out)) == sorted(keys)


# ------------------------------------------------------------------------------------ pair lists
def test_an_excel_pairs_file(tmp_path, views):
    """UTF-8 BOM, a header row, semicolons, ``./`` spellings of the same names: one pair each."""
    folder, names, K = views
    rows = [f"./{names[0]};{names[1]}", f"{names[0]};{names[1]}", f"{names[1]};.//{names[2]}"]
    (tmp_path / "pairs.csv").write_text(
        "\ufeffImage 1;Image 2\r\n" + "\r\n".join(rows) + "\r\n", encoding="utf-8"
    )
    out = tmp_path / "o.jsonl"
    proc = _run("batch", tmp_path / "pairs.csv", "--images", folder, "-o", out, "--K", K, "--workers", "1")
    assert proc.returncode == 0, proc.stderr
    assert "merged 1 repeated pair line" in proc.stderr
    assert sorted(r["pair"] for r in read_rows(out)) == sorted(
        [f"{names[0]}\t{names[1]}", f"{names[1]}\t{names[2]}"]
    )


def test_names_outside_the_images_folder(tmp_path, views):
    folder, names, K = views
    secret = tmp_path / "secret.png"
    secret.write_text("password: hunter2\n")
    (tmp_path / "pairs.txt").write_text(f"{names[0]}\t../secret.png\n")
    images = tmp_path / "images"
    shutil.copytree(folder, images)
    common = ["--images", images, "-o", tmp_path / "o.jsonl", "--K", K, "--workers", "1"]
    proc = _run("batch", tmp_path / "pairs.txt", *common)
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(lines) == 1 and "--allow-outside" in lines[0], proc.stderr
    (tmp_path / "abs.txt").write_text(f"{names[0]} {secret}\n")
    assert _run("batch", tmp_path / "abs.txt", *common).returncode == 2
    allowed = _run("batch", tmp_path / "pairs.txt", *common, "--allow-outside", "--fail-on", "never")
    assert allowed.returncode == 0, allowed.stderr
    (row,) = read_rows(tmp_path / "o.jsonl")
    assert row["status"] == "error" and "hunter2" not in row["error"]["message"]
    assert "password" not in allowed.stdout + allowed.stderr


def test_the_sync_cancel_race_of_distributed_is_filtered_and_nothing_else():
    """Ctrl-C before ``distributed.utils.sync`` assigned its future: the queued ``cancel`` raises
    NameError on the loop thread and Tornado logs it. Rebuild that frame (a function named cancel in
    distributed/utils.py reading an unassigned free variable) and check the filter drops only it."""
    import logging
    import sys

    import distributed.utils

    from epipolar.batch.cluster import _SyncCancelRace

    source = "def outer():\n    def cancel():\n        return future\n    return cancel\n    future = None\n"
    namespace: dict = {}
    exec(compile(source, distributed.utils.__file__, "exec"), namespace)

    def record_of(call):
        try:
            call()
        except NameError:
            return logging.LogRecord(
                "tornado.application", logging.ERROR, "", 0, "callback", None, sys.exc_info()
            )
        raise AssertionError("expected a NameError")

    def elsewhere():
        raise NameError("a bug of ours")

    race = _SyncCancelRace()
    assert race.filter(record_of(namespace["outer"]())) is False
    assert race.filter(record_of(elsewhere)) is True
    plain = logging.LogRecord("tornado.application", logging.ERROR, "", 0, "no exception", None, None)
    assert race.filter(plain) is True
