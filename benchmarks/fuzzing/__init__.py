"""Mutation fuzzing of the ``epipolar`` command line.

Real inputs (an image pair rendered from a scikit-image photograph, calibration files in every format
we read) are mutated — truncated, bytes flipped, headers corrupted, dimensions lied about, files swapped —
and each command is run on them, time-bounded. A case passes when the command either works (exit 0 or 1)
or fails the way docs/cli.md promises: exit code 2 and exactly one line on stderr, with no traceback and no
"internal error". Hangs are cases that exceed the time bound.

Cases run in one long-lived worker process (imports are paid once); a case that hangs gets the worker
killed and a fresh one started, so a hang is counted, never waited out.

    cases = generate_cases(folder, n=300, seed=0)
    outcomes = run_cases(cases, timeout_s=30)
    summarize(outcomes)  # {"cases": 300, "traceback": 0, "hang": 0, "bad_failure": 0, ...}
"""

from fuzzing.cases import CASE_BUILDERS, CASE_WEIGHTS, Case, generate_cases, lost_or_duplicated
from fuzzing.mutations import BINARY_MUTATIONS, TEXT_MUTATIONS
from fuzzing.runner import (
    BAD_FAILURE,
    CLEAN_ERROR,
    DATA_LOSS,
    HANG,
    OK,
    TRACEBACK,
    Outcome,
    classify,
    run_cases,
    summarize,
)
from fuzzing.seeds import write_seed_inputs

__all__ = [
    "BAD_FAILURE",
    "BINARY_MUTATIONS",
    "CASE_BUILDERS",
    "CASE_WEIGHTS",
    "CLEAN_ERROR",
    "DATA_LOSS",
    "HANG",
    "OK",
    "TEXT_MUTATIONS",
    "TRACEBACK",
    "Case",
    "Outcome",
    "classify",
    "generate_cases",
    "lost_or_duplicated",
    "run_cases",
    "summarize",
    "write_seed_inputs",
]
