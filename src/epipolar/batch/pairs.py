"""Pair lists: which image pairs a batch runs, read from an hloc-style text file or a CSV.

Text: one pair per line, ``name1 name2`` separated by white space (hloc's ``pairs.txt``), or by a tab
when a name contains spaces. CSV (a ``.csv`` or ``.tsv`` suffix): two columns separated by commas,
semicolons or tabs (the first data line decides, as Excel writes them by locale), optionally under
a header row. In both, a UTF-8 byte-order mark is ignored and blank lines and lines starting with
``#`` are skipped.

Names are paths relative to the images folder, normalised (``./a b.png`` and ``a b.png`` are one
image); a name that leaves the folder (absolute, or through ``..``) is refused unless
``allow_outside``. A pair listed twice (also in another spelling) runs once; ``PairList.merged``
says how many lines were merged.
"""

from __future__ import annotations

import csv
import io
import posixpath
import re
from dataclasses import dataclass
from pathlib import Path

from epipolar.errors import InputError
from epipolar.io.image_formats import SUFFIX_FORMAT
from epipolar.io.text import read_text

#: Header words of the two columns (lower case, spaces / "_" / "-" removed) that tools write.
_HEADER_WORDS = {"image", "image0", "image1", "image2", "name", "name0", "name1", "name2", "img0", "img1"}
_HEADER_WORDS |= {"img2", "left", "right", "file1", "file2", "path1", "path2", "query", "reference"}
_SEPARATORS = ",;\t"


@dataclass(frozen=True)
class Pair:
    """One image pair of a batch: names relative to the images folder."""

    name1: str
    name2: str

    @property
    def key(self) -> str:
        """The pair's stable key, ``"name1 name2"`` (a tab instead of the space when a name holds a
        space, so that the key stays unambiguous): one result row per key."""
        separator = "\t" if " " in self.name1 or " " in self.name2 else " "
        return f"{self.name1}{separator}{self.name2}"


class PairList(list):
    """The pairs of a pair list in file order; ``merged``: lines dropped as repeats of an earlier pair."""

    merged: int = 0


def read_pairs(path: str | Path, allow_outside: bool = False) -> PairList:
    """Read a pair list (text or, for a ``.csv`` / ``.tsv`` suffix, CSV), in file order without repeats.

    Raises:
        InputError naming the file and line of the first malformed line or name outside the images
        folder, or when no pair is listed.
    """
    p = Path(path)
    text = read_text(p, "PAIRS")
    csv_format = p.suffix.lower() in (".csv", ".tsv")
    pairs = parse_pairs(text, csv_format=csv_format, source=str(p), allow_outside=allow_outside)
    if not pairs:
        raise InputError(f"PAIRS: expected at least one pair in {p}, found none")
    return pairs


def parse_pairs(
    text: str, csv_format: bool = False, source: str = "pairs", allow_outside: bool = False
) -> PairList:
    """Parse the content of a pair list; ``source`` names it in error messages."""
    out: dict[str, Pair] = {}
    seen = 0
    rows = list(_rows(text.removeprefix("\ufeff"), csv_format))
    for index, (number, fields) in enumerate(rows):
        if index == 0 and csv_format and _is_header(fields, rows[1:]):
            continue
        names = [f.strip() for f in fields]
        if len(names) != 2 or not all(names):
            raise InputError(
                f"{source}:{number}: expected two image names 'name1 name2', got {len(names)} field(s)"
                + (" (one empty)" if len(names) == 2 else "")
            )
        pair = Pair(*(_normalised(name, source, number, allow_outside) for name in names))
        seen += 1
        out.setdefault(pair.key, pair)
    pairs = PairList(out.values())
    pairs.merged = seen - len(pairs)
    return pairs


def _rows(text: str, csv_format: bool):
    separator = None
    for number, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if not stripped or stripped.startswith("#"):
            continue
        if csv_format:
            separator = separator or _separator(stripped)
            yield number, next(csv.reader(io.StringIO(stripped), delimiter=separator))
        elif "\t" in stripped:
            yield number, stripped.split("\t")
        else:
            yield number, stripped.split()


def _separator(line: str) -> str:
    """The CSV separator of a file from its first data line: the one of , ; tab that occurs in it
    (outside quotes), preferring the first listed."""
    unquoted = re.sub(r'"[^"]*"', "", line)
    return next((s for s in _SEPARATORS if s in unquoted), ",")


def _is_header(fields: list[str], rest: list) -> bool:
    """A first CSV row is a header when its cells are column words (image1, Left, "Image 2", ...), or
    when none of its cells has an image suffix while the next row's do."""
    cells = [re.sub(r"[\s_\-]", "", f).lower() for f in fields]
    if cells and all(c in _HEADER_WORDS for c in cells):
        return True

    def has_suffix(row: list[str]) -> bool:
        return any(Path(f.strip()).suffix.lower() in SUFFIX_FORMAT for f in row)

    return bool(rest) and not has_suffix(fields) and has_suffix(rest[0][1])


def _normalised(name: str, source: str, number: int, allow_outside: bool) -> str:
    """``./a//b.png`` -> ``a/b.png``; a name outside the `images` folder is refused unless allowed."""
    if any(ord(c) < 32 for c in name):
        raise InputError(f"{source}:{number}: an image name contains a control character (tab, newline)")
    clean = posixpath.normpath(name)
    outside = clean.startswith("/") or clean == ".." or clean.startswith("../")
    if outside and not allow_outside:
        raise InputError(
            f"{source}:{number}: image {clean!r} is outside the `images` folder (absolute or through "
            "'..'); `allow_outside` reads it"
        )
    return clean


def unique_images(pairs: list[Pair]) -> list[str]:
    """Image names in order of first use."""
    return list(dict.fromkeys(name for pair in pairs for name in (pair.name1, pair.name2)))
