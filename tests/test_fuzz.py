"""The CI part of the command-line fuzzer (benchmarks/fuzz.py runs thousands of cases).

The fuzzer is a development tool: it lives in ``benchmarks/fuzzing``, outside the package users import.
"""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import fuzzing as fuzz  # noqa: E402

#: Cases per CI run: every mutation of every command's inputs several times, in about 25 s.
CI_CASES = 450


@pytest.mark.parametrize(
    ("exit_code", "stderr", "uncaught", "kind"),
    [
        (0, "", None, fuzz.OK),
        (1, "", None, fuzz.OK),
        (2, "error: image1: x.png is truncated\n", None, fuzz.CLEAN_ERROR),
        (2, "libpng error: CRC error\nerror: image1: cannot decode\n", None, fuzz.BAD_FAILURE),
        (2, "", None, fuzz.BAD_FAILURE),
        (3, "error: something\n", None, fuzz.BAD_FAILURE),
        (2, "internal error: KeyError: 'x' (rerun with --debug)\n", None, fuzz.TRACEBACK),
        (1, "Traceback (most recent call last):\n  ...\n", None, fuzz.TRACEBACK),
        (None, "", "ZeroDivisionError: division by zero", fuzz.TRACEBACK),
    ],
)
def test_classify(exit_code, stderr, uncaught, kind):
    assert fuzz.classify(exit_code, stderr, uncaught) == kind


def test_cases_are_reproducible(tmp_path):
    first = fuzz.generate_cases(tmp_path / "a", 40, seed=7)
    second = fuzz.generate_cases(tmp_path / "b", 40, seed=7)
    strip = [(c.mutation, [a.replace(str(tmp_path / "a"), "") for a in c.args]) for c in first]
    assert strip == [(c.mutation, [a.replace(str(tmp_path / "b"), "") for a in c.args]) for c in second]
    assert len({case.mutation for case in first}) > 8


def test_unknown_command_is_refused(tmp_path):
    with pytest.raises(ValueError, match="unknown"):
        fuzz.generate_cases(tmp_path, 1, commands=["nope"])


def test_mutated_inputs_give_no_tracebacks_hangs_or_messy_failures(tmp_path):
    cases = fuzz.generate_cases(tmp_path, CI_CASES, seed=2026)
    outcomes = fuzz.run_cases(cases, timeout_s=60)
    summary = fuzz.summarize(outcomes)
    bad = [o for o in outcomes if o.kind not in (fuzz.OK, fuzz.CLEAN_ERROR)]
    details = "\n".join(
        f"{o.kind} {o.case.mutation} exit={o.exit_code}: {o.stderr[:300]!r}" for o in bad[:10]
    )
    assert not bad, f"{summary}\n{details}"
    # The mutations really break things, and some inputs stay usable: both outcomes occur.
    assert summary[fuzz.CLEAN_ERROR] > CI_CASES // 2
    assert summary[fuzz.OK] > 0


def test_batch_results_check_finds_lost_and_repeated_pairs(tmp_path):
    results = tmp_path / "rows.jsonl"
    case = fuzz.Case("batch", "x", (), str(results), ("a b", "c d"))
    assert fuzz.lost_or_duplicated(case) == "no results file"
    results.write_text('{"pair": "a b"}\n{"pair": "c d"}\n')
    assert fuzz.lost_or_duplicated(case) is None
    results.write_text('{"pair": "a b"}\n{"pair": "a b"}\n')
    assert "lost ['c d'], duplicated ['a b']" in fuzz.lost_or_duplicated(case)
    results.write_text('{"pair": "a b"}\n{"pai')
    assert "unreadable row" in fuzz.lost_or_duplicated(case)
