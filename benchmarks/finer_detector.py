"""What if the escalation's finer look used another detector? ``benchmarks/pipeline.py``'s protocol.

Issue 12's time target (``analyze`` defaults <= 1.5x the guide's ORB recipe) is missed because the
finer look's SIFT detection alone costs about twice the guide's whole pair, and KITTI's first attempt
(SIFT 2000 on 761x230) several times the guide's ORB. This script measures one way out without
touching the first attempt: ``epipolar.escalation.finer`` is wrapped, in this process only, so that
every finer attempt detects with ``--detector`` (its budget and side as the policy sets them); the
guide's recipe runs in the same loop, taking turns per pair. The rows read as ``pipeline.py``'s.

    PYTHONPATH=$PWD/src .venv/bin/python benchmarks/finer_detector.py [--detector akaze]
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

import pipeline  # benchmarks/pipeline.py, beside this script

import epipolar.escalation as escalation
from epipolar.bench.datasets import kitti_pairs, strecha_pairs


def use_detector_for_finer_looks(detector: str) -> None:
    """Wrap ``escalation.finer`` so that each finer attempt detects with ``detector``."""
    finer = escalation.finer

    def finer_with(opts, sizes):
        nxt = finer(opts, sizes)
        return None if nxt is None else replace(nxt, features=detector)

    escalation.finer = finer_with


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=pipeline.DEFAULT_DATA)
    parser.add_argument("--detector", default="akaze", help="the finer look's detector (features=...)")
    args = parser.parse_args()
    use_detector_for_finer_looks(args.detector)
    pose = args.data / "pose"
    sets = {
        "fountain": strecha_pairs(pose / "strecha_fountain-P11"),
        "entry-P10": strecha_pairs(pose / "strecha_entry-P10"),
        "kitti1": kitti_pairs(pose / "kitti_odometry_seq1"),
    }
    label = f"epipolar.analyze, finer look with {args.detector}"
    methods = {pipeline.GUIDE: None, label: {}}
    pipeline.print_header()
    ratios = []
    for name, pairs in sets.items():
        summary = pipeline.run_set(name, pairs, methods)
        guide, ours = summary[pipeline.GUIDE], summary[label]
        ratios.append((name, ours["seconds"] / guide["seconds"], ours["cpu"] / guide["cpu"]))
    print()
    for name, wall, cpu in ratios:
        print(f"- {name}: time {wall:.2f}x the guide's (wall), CPU {cpu:.2f}x")


if __name__ == "__main__":
    main()
