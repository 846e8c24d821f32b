"""The hybrid workflow end to end: classical matching with the learned matcher as its fallback.

On the same image files in the same run (``benchmarks/pipeline.py``'s protocol and table: the methods
take turns on each pair), per shared pose set:
- the guide's recipe (ORB 2000, F RANSAC, E, recoverPose), the anchor;
- ``epipolar.analyze`` with its defaults (SIFT, the resolution policy on);
- ``epipolar.analyze(..., retry=True)``: when the verdict is not reliable, the retry the failed checks
  suggest, which is the ``learned`` preset when classical matching is thin and the extra is installed;
- ``epipolar.analyze(..., preset="learned")`` (the learned matcher alone, with its own escalation), on
  the sets of ``--learned-sets`` only (default ScanNet: on the 3072 px Strecha images its finer looks
  cost tens of seconds a pair).

After the table, per set: how many pairs the retry ran and how many of its results the learned
matcher produced (the chosen attempt's detector), and the issue-16 reading (ScanNet AUC@10, no wrong
pair reliable). Needs the learned extra (``make learned``).

    .venv/bin/python benchmarks/hybrid.py [--data ../shared/data] [--sets scannet fountain ...]
        [--learned-sets scannet ...]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import pipeline

from epipolar.bench.datasets import kitti_pairs, scannet_pairs, strecha_pairs
from epipolar.config import PRESETS
from epipolar.learned import require

RETRY = "epipolar.analyze (retry=True)"
LEARNED = "epipolar.analyze (preset='learned')"
SETS = {
    "scannet": lambda data: scannet_pairs(data / "pose" / "superglue_scannet_sample"),
    "fountain": lambda data: strecha_pairs(data / "pose" / "strecha_fountain-P11"),
    "entry-P10": lambda data: strecha_pairs(data / "pose" / "strecha_entry-P10"),
    "kitti1": lambda data: kitti_pairs(data / "pose" / "kitti_odometry_seq1"),
}


def chosen_detector(record: dict) -> str | None:
    """The detector of the attempt a result came from (None: the first attempt's, not recorded)."""
    for attempt in record["attempts"]:
        if attempt.get("chosen"):
            return attempt["changes"].get("features")
    return None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=pipeline.DEFAULT_DATA)
    parser.add_argument("--sets", nargs="+", default=list(SETS), choices=list(SETS))
    parser.add_argument("--learned-sets", nargs="*", default=["scannet"], choices=list(SETS))
    args = parser.parse_args()
    require("benchmarks/hybrid.py")
    learned = PRESETS["learned"].features
    pipeline.print_header()
    notes = []
    for name in args.sets:
        methods = {pipeline.GUIDE: None, pipeline.DEFAULTS: {}, RETRY: {"retry": True}}
        if name in args.learned_sets:
            methods[LEARNED] = {"preset": "learned"}
        summary = pipeline.run_set(name, SETS[name](args.data), methods)
        rows = summary["_rows"]
        retried = [r for r in rows[RETRY] if r["attempts"]]  # empty when one attempt settled it
        by_learned = [r for r in rows[RETRY] if chosen_detector(r) == learned]
        notes.append(
            f"{name}: retry=True gave {len(by_learned)} of {len(rows[RETRY])} results from the learned "
            f"matcher ({learned}); {sum(r['verdict'] == 'reliable' for r in by_learned)} of those reliable, "
            f"{sum(r['verdict'] == 'reliable' and r['error'] > pipeline.WRONG_DEG for r in by_learned)} "
            f"reliable and > {pipeline.WRONG_DEG:g} deg off; {len(retried)} pairs ran more than one attempt"
        )
        for label in methods:
            if label != pipeline.GUIDE:
                stats = summary[label]
                notes.append(
                    f"{name}, {label}: AUC@10 {stats['auc'][1]:.1f}, reliable and > "
                    f"{pipeline.WRONG_DEG:g} deg off: {stats['wrong']}"
                )
    print()
    for line in notes:
        print(f"- {line}")


if __name__ == "__main__":
    main()
