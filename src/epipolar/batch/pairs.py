"""Pair lists: which image pairs a batch runs, read from an hloc-style text file or a CSV.

Text: one pair per line, ``name1 name2`` separated by white space (hloc's ``pairs.txt``).
CSV: two columns ``name1,name2``, optionally under a header row (``image1,image2``, ``name1,name2`` or
``image0,image1``). In both, blank lines and lines starting with ``#`` are skipped. Names are paths
relative to the images folder and contain no white space, so that the key ``"name1 name2"`` of each
pair is unambiguous. A pair listed twice runs once.
"""

from __future__ import annotations

import csv
import io
from dataclasses import dataclass
from pathlib import Path

from epipolar.errors import InputError
from epipolar.io.text import read_text

_HEADERS = {("image1", "image2"), ("name1", "name2"), ("image0", "image1"), ("name0", "name1")}


@dataclass(frozen=True)
class Pair:
    """One image pair of a batch: names relative to the images folder."""

    name1: str
    name2: str

    @property
    def key(self) -> str:
        """The pair's stable key, ``"name1 name2"``: one result row per key."""
        return f"{self.name1} {self.name2}"


def read_pairs(path: str | Path) -> list[Pair]:
    """Read a pair list (text or, for a ``.csv`` suffix, CSV), in file order without repeats.

    Raises:
        InputError naming the file and line of the first malformed line, or when no pair is listed.
    """
    p = Path(path)
    text = read_text(p, "PAIRS")
    pairs = parse_pairs(text, csv_format=p.suffix.lower() == ".csv", source=str(p))
    if not pairs:
        raise InputError(f"PAIRS: expected at least one pair in {p}, found none")
    return pairs


def parse_pairs(text: str, csv_format: bool = False, source: str = "pairs") -> list[Pair]:
    """Parse the content of a pair list; ``source`` names it in error messages."""
    out: dict[str, Pair] = {}
    for index, (number, fields) in enumerate(_rows(text, csv_format)):
        if index == 0 and csv_format and tuple(f.strip().lower() for f in fields) in _HEADERS:
            continue
        names = [f.strip() for f in fields]
        if len(names) != 2 or not all(names):
            shown = ",".join(fields) if csv_format else " ".join(fields)
            raise InputError(f"{source}:{number}: expected two image names 'name1 name2', got {shown!r}")
        if csv_format and any(len(name.split()) != 1 for name in names):
            raise InputError(f"{source}:{number}: image names must not contain white space, got {names!r}")
        pair = Pair(*names)
        out.setdefault(pair.key, pair)
    return list(out.values())


def _rows(text: str, csv_format: bool):
    for number, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if not stripped or stripped.startswith("#"):
            continue
        if csv_format:
            yield number, next(csv.reader(io.StringIO(stripped)))
        else:
            yield number, stripped.split()


def unique_images(pairs: list[Pair]) -> list[str]:
    """Image names in order of first use."""
    return list(dict.fromkeys(name for pair in pairs for name in (pair.name1, pair.name2)))
