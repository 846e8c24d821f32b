"""Many pairs: pair lists, a per-image feature cache, resumable JSONL results, Dask or a process pool.

See docs/batch.md. ``run_batch`` is the entry point; ``select_initial_pairs`` (sequence.py) picks
VO / SLAM initialization pairs with it.
"""

from epipolar.batch.cache import FeatureCache, FeatureSettings
from epipolar.batch.cameras import CameraSet, load_camera_map
from epipolar.batch.pairs import Pair, parse_pairs, read_pairs, unique_images
from epipolar.batch.results import ResultsLog, export_parquet, iter_rows, read_rows
from epipolar.batch.runner import BatchStats, run_batch

__all__ = [
    "BatchStats",
    "CameraSet",
    "FeatureCache",
    "FeatureSettings",
    "Pair",
    "ResultsLog",
    "export_parquet",
    "iter_rows",
    "load_camera_map",
    "parse_pairs",
    "read_pairs",
    "read_rows",
    "run_batch",
    "unique_images",
]
