"""Fuzz the ``epipolar`` command line with thousands of mutated real inputs and count what goes wrong.

A case is fine when the command works (exit 0 / 1) or fails cleanly (exit 2, one line on stderr).
Tracebacks, hangs (over --timeout seconds) and messy failures are counted per command and mutation.

    .venv/bin/python benchmarks/fuzz.py [--cases 2000] [--seed 0] [--timeout 30] [--commands analyze ...]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from collections import Counter
from pathlib import Path

import fuzzing as fuzz  # benchmarks/fuzzing, beside this script


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--cases", type=int, default=2000)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--timeout", type=float, default=30.0, help="seconds per case before it is a hang")
    parser.add_argument("--commands", nargs="*", default=None, choices=sorted(fuzz.CASE_BUILDERS))
    parser.add_argument("--json", type=Path, default=None, help="write every bad outcome here")
    args = parser.parse_args()

    with tempfile.TemporaryDirectory(prefix="epipolar-fuzz-") as folder:
        cases = fuzz.generate_cases(Path(folder), args.cases, seed=args.seed, commands=args.commands)
        tic = time.perf_counter()
        outcomes = fuzz.run_cases(cases, timeout_s=args.timeout)
        seconds = time.perf_counter() - tic

    summary = fuzz.summarize(outcomes)
    kinds = (fuzz.OK, fuzz.CLEAN_ERROR, fuzz.TRACEBACK, fuzz.HANG, fuzz.BAD_FAILURE, fuzz.DATA_LOSS)
    print(f"{summary['cases']} cases in {seconds:.0f} s (seed {args.seed}, timeout {args.timeout:g} s)\n")
    print("| command | cases | " + " | ".join(kinds) + " |")
    print("|---|---|" + "---|" * len(kinds))
    for command in sorted(summary["per_command"]):
        counts = Counter(o.kind for o in outcomes if o.case.command == command)
        row = " | ".join(str(counts.get(kind, 0)) for kind in kinds)
        print(f"| {command} | {summary['per_command'][command]} | {row} |")
    print("\n| mutation | cases | clean errors | worked |")
    print("|---|---|---|---|")
    for mutation in sorted(summary["per_mutation"]):
        mine = [o for o in outcomes if o.case.mutation.split(":")[-1] == mutation]
        clean = sum(o.kind == fuzz.CLEAN_ERROR for o in mine)
        worked = sum(o.kind == fuzz.OK for o in mine)
        print(f"| {mutation} | {len(mine)} | {clean} | {worked} |")
    bad = [o for o in outcomes if o.kind not in (fuzz.OK, fuzz.CLEAN_ERROR)]
    print(
        f"\ntracebacks {summary[fuzz.TRACEBACK]}, hangs {summary[fuzz.HANG]}, "
        f"messy failures {summary[fuzz.BAD_FAILURE]}, batch runs that lost or repeated a pair "
        f"{summary[fuzz.DATA_LOSS]}; slowest case {summary['slowest_s']:.1f} s"
    )
    for outcome in bad[:20]:
        print(f"  {outcome.kind} {outcome.case.mutation} exit={outcome.exit_code}: {outcome.stderr[:200]!r}")
    if args.json is not None:
        args.json.write_text(json.dumps([o.to_dict() for o in bad], indent=2))


if __name__ == "__main__":
    main()
