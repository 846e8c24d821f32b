"""Ways to break a file: truncation, flipped bytes, corrupt headers, lying dimensions, edited text."""

from __future__ import annotations

import re
from collections.abc import Callable

import numpy as np


def _truncate(data: bytes, rng: np.random.Generator) -> bytes:
    return data[: int(rng.integers(0, max(1, len(data))))]


def _flip_bytes(data: bytes, rng: np.random.Generator) -> bytes:
    buffer = bytearray(data)
    for index in rng.integers(0, len(buffer), size=int(rng.integers(1, 32))):
        buffer[index] ^= int(rng.integers(1, 256))
    return bytes(buffer)


def _corrupt_header(data: bytes, rng: np.random.Generator) -> bytes:
    """Overwrite bytes among the first 64, where formats keep magic numbers, sizes and types."""
    buffer = bytearray(data)
    for index in rng.integers(0, min(64, len(buffer)), size=int(rng.integers(1, 8))):
        buffer[index] = int(rng.integers(0, 256))
    return bytes(buffer)


def _zero_run(data: bytes, rng: np.random.Generator) -> bytes:
    start = int(rng.integers(0, len(data)))
    length = int(rng.integers(1, max(2, len(data) // 4)))
    return data[:start] + bytes(min(length, len(data) - start)) + data[start + length :]


def _garbage(data: bytes, rng: np.random.Generator) -> bytes:
    return rng.integers(0, 256, size=int(rng.integers(0, 4096)), dtype=np.uint8).tobytes()


def _empty(data: bytes, rng: np.random.Generator) -> bytes:
    return b""


def _duplicate_chunk(data: bytes, rng: np.random.Generator) -> bytes:
    start = int(rng.integers(0, len(data)))
    end = min(len(data), start + int(rng.integers(1, 512)))
    return data[:end] + data[start:end] * int(rng.integers(1, 8)) + data[end:]


def _huge_png_dimensions(data: bytes, rng: np.random.Generator) -> bytes:
    """A PNG whose header claims a gigantic size (a decompression bomb); other files get flipped bytes."""
    if not data.startswith(b"\x89PNG"):
        return _flip_bytes(data, rng)
    width = int(rng.choice([0, 1, 65535, 200_000, 2**31 - 1]))
    height = int(rng.choice([0, 1, 65535, 200_000, 2**31 - 1]))
    return data[:16] + width.to_bytes(4, "big") + height.to_bytes(4, "big") + data[24:]


def _text_edit(data: bytes, rng: np.random.Generator) -> bytes:
    """Calibration-file edits: numbers replaced by odd values, keys renamed, lines dropped."""
    text = data.decode("utf-8", errors="replace")
    lines = text.splitlines()
    if not lines:
        return data
    choice = int(rng.integers(0, 4))
    index = int(rng.integers(0, len(lines)))
    odd = str(rng.choice(["-1", "0", "nan", "inf", "1e309", "-420", "'x'", "[]", "{}", "99999", "1e-30"]))
    if choice == 0:
        del lines[index]
    elif choice == 1:
        lines[index] = lines[index].replace(":", "_renamed:", 1)
    elif choice == 2:
        numbers = list(re.finditer(r"-?\d+(\.\d*)?", text))
        if numbers:
            hit = numbers[int(rng.integers(0, len(numbers)))]
            return (text[: hit.start()] + odd + text[hit.end() :]).encode()
    else:
        lines.insert(
            index, str(rng.choice(["!!python/object:os.system", "- - -", ": :", "{{{", "\t\tkey: [1,"]))
        )
    return "\n".join(lines).encode()


BINARY_MUTATIONS: dict[str, Callable[[bytes, np.random.Generator], bytes]] = {
    "truncate": _truncate,
    "flip_bytes": _flip_bytes,
    "corrupt_header": _corrupt_header,
    "zero_run": _zero_run,
    "garbage": _garbage,
    "empty": _empty,
    "duplicate_chunk": _duplicate_chunk,
    "huge_dimensions": _huge_png_dimensions,
}
TEXT_MUTATIONS = {**BINARY_MUTATIONS, "text_edit": _text_edit}
