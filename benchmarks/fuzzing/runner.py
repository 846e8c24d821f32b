"""Running cases time-bounded in a worker process, and judging what each did."""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import tempfile
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import asdict, dataclass

import cv2

from fuzzing.cases import Case, lost_or_duplicated

#: Outcome kinds; only the first two are acceptable. DATA_LOSS: a batch run that lost or repeated a pair.
OK, CLEAN_ERROR, TRACEBACK, HANG, BAD_FAILURE = "ok", "clean_error", "traceback", "hang", "bad_failure"
DATA_LOSS = "data_loss"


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
