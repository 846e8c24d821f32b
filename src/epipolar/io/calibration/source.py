"""Reading a calibration file's text: existence checks, gzip, UTF-8 / UTF-16, the ``file#camera`` selector.

Every problem is a one-line :class:`CalibrationError` naming the file.
"""

from __future__ import annotations

import gzip
import io
import os
import zlib
from pathlib import Path

from epipolar.errors import CalibrationError

#: Calibration files are small; a larger one (or a gzip bomb) is refused before it is read whole.
MAX_BYTES = 64 * 1024 * 1024
_GZIP_MAGIC = b"\x1f\x8b"
_UTF16_BOMS = (b"\xff\xfe", b"\xfe\xff")


def split_selector(path: str | os.PathLike[str]) -> tuple[Path, str | None]:
    """``"rig.yaml#right"`` -> ``(Path("rig.yaml"), "right")``; a path that exists as given is kept whole.

    The selector names one camera of a multi-camera file (``left`` / ``right``, ``cam1``, ``P2``,
    a COLMAP camera id ...; docs/cli.md lists them per format).
    """
    if not isinstance(path, (str, os.PathLike)):
        raise CalibrationError(f"path: expected a file path, got {type(path).__name__}")
    text = os.fspath(path)
    if "#" in text and not Path(text).exists():
        base, _, which = text.rpartition("#")
        return Path(base), which or None
    return Path(text), None


def check_file(p: Path) -> None:
    if not p.exists():
        raise CalibrationError(f"{p}: calibration file not found")
    if p.is_dir():
        raise CalibrationError(f"{p}: expected a calibration file, got a directory")
    if not p.is_file():
        raise CalibrationError(f"{p}: expected a regular calibration file (not a FIFO or device)")
    size = p.stat().st_size
    if size > MAX_BYTES:
        raise CalibrationError(f"{p}: {size} bytes is too large for a calibration file (limit {MAX_BYTES})")


def read_text(p: Path) -> str:
    """The file's text: gunzipped when it starts with the gzip magic, decoded from UTF-8 or UTF-16 (BOM)."""
    check_file(p)
    try:
        raw = p.read_bytes()
    except OSError as exc:
        raise CalibrationError(f"{p}: cannot read calibration file: {exc.strerror or exc}") from None
    if raw.startswith(_GZIP_MAGIC):
        raw = _gunzip(p, raw)
    if not raw.strip():
        raise CalibrationError(f"{p}: calibration file is empty")
    return _decode(p, raw)


def _gunzip(p: Path, raw: bytes) -> bytes:
    try:
        with gzip.GzipFile(fileobj=io.BytesIO(raw)) as stream:
            data = stream.read(MAX_BYTES + 1)
    except (OSError, EOFError, zlib.error) as exc:
        raise CalibrationError(f"{p}: damaged gzip data: {exc}") from None
    if len(data) > MAX_BYTES:
        raise CalibrationError(f"{p}: unpacks to more than {MAX_BYTES} bytes: not a calibration file")
    return data


def _decode(p: Path, raw: bytes) -> str:
    binary = f"{p}: expected a text calibration file (YAML, XML, JSON or text), got binary data"
    if raw[:2] in _UTF16_BOMS:
        try:
            return raw.decode("utf-16")
        except UnicodeDecodeError:
            raise CalibrationError(binary) from None
    # UTF-16 without a BOM: every other byte of ASCII text is zero.
    if len(raw) >= 4 and raw[1::2].count(0) > 0.9 * (len(raw) // 2) and raw[0] != 0:
        return _strict(p, raw, "utf-16-le", binary)
    if len(raw) >= 4 and raw[0::2].count(0) > 0.9 * (len(raw) // 2) and raw[1] != 0:
        return _strict(p, raw, "utf-16-be", binary)
    text = _strict(p, raw, "utf-8-sig", binary)
    if "\x00" in text:
        raise CalibrationError(binary)
    return text


def _strict(p: Path, raw: bytes, encoding: str, message: str) -> str:
    try:
        return raw.decode(encoding)
    except UnicodeDecodeError:
        raise CalibrationError(message) from None
