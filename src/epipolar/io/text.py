"""Text files read whole: one error form for a missing or unreadable file."""

from __future__ import annotations

import os
from pathlib import Path

from epipolar.errors import InputError


def read_text(path: str | os.PathLike[str], name: str) -> str:
    """The UTF-8 text of ``path`` without a leading byte-order mark (Excel and Notepad write one);
    InputError naming the argument ``name`` when it cannot be read."""
    p = Path(path)
    try:
        return p.read_text(encoding="utf-8-sig")
    except FileNotFoundError:
        raise InputError(f"{name}: file not found: {p}") from None
    except UnicodeDecodeError:
        raise InputError(f"{name}: cannot read {p}: expected UTF-8 text") from None
    except OSError as exc:
        raise InputError(f"{name}: cannot read {p}: {exc.strerror or exc}") from None
