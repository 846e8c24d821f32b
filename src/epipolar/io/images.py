"""Load images safely: clear errors for missing, empty, truncated, undecodable or oversized files.

``cv2.imread`` returns ``None`` for every failure and decodes a truncated JPEG into an image with a grey
bottom (only a warning on stderr). Here the file is read once, its header is parsed to refuse
oversized images *before* decoding (a 50 kB PNG can expand to gigabytes), PNG and JPEG are checked for
their end markers, and only then is the content handed to ``cv2.imdecode``.

All images come back as uint8, (H, W) grey or (H, W, 3) BGR (OpenCV's channel order). Pixels are
returned as stored: the EXIF orientation tag is ignored, so that the pixel grid is the sensor's, the one
a calibration refers to.
"""

from __future__ import annotations

import contextlib
import contextvars
import os
import re
import struct
import sys
import tempfile
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from epipolar.errors import ImageError
from epipolar.validation import check_positive

#: Default limit on width * height of a decoded image (100 megapixels, about 300 MB as BGR).
DEFAULT_MAX_PIXELS = 100_000_000

#: The limit ``load_image`` applies when none is passed; ``pixel_limit`` changes it for a block.
_PIXEL_LIMIT: contextvars.ContextVar[int] = contextvars.ContextVar("max_pixels", default=DEFAULT_MAX_PIXELS)

_SHAPES = "(H, W), (H, W, 1), (H, W, 3) or (H, W, 4)"
_SUFFIX_FORMAT = {
    ".png": "PNG",
    ".jpg": "JPEG",
    ".jpeg": "JPEG",
    ".jpe": "JPEG",
    ".bmp": "BMP",
    ".dib": "BMP",
    ".tif": "TIFF",
    ".tiff": "TIFF",
    ".webp": "WebP",
    ".gif": "GIF",
    ".pbm": "PNM",
    ".pgm": "PNM",
    ".ppm": "PNM",
    ".pnm": "PNM",
    ".pam": "PNM",
    ".ras": "Sun raster",
    ".sr": "Sun raster",
    ".jp2": "JPEG 2000",
    ".j2k": "JPEG 2000",
    ".avif": "AVIF",
}
_SUPPORTED = "PNG, JPEG, TIFF, BMP, WebP, PNM/PAM, GIF, JPEG 2000, AVIF, Sun raster"


@contextlib.contextmanager
def pixel_limit(max_pixels: int) -> Iterator[None]:
    """Within this block, ``load_image`` refuses files over ``max_pixels`` (instead of 100 MP).

    Every image the pipeline opens goes through ``load_image``, so one block sets the limit for a
    whole command (``--max-pixels``) without passing it through each function.

    >>> with pixel_limit(400_000_000):
    ...     pass  # analyze(...) may now open images of up to 400 MP
    """
    limit = int(check_positive(max_pixels, "max_pixels"))
    token = _PIXEL_LIMIT.set(limit)
    try:
        yield
    finally:
        _PIXEL_LIMIT.reset(token)


def current_pixel_limit() -> int:
    """The limit ``load_image`` applies now (``pixel_limit``'s, else ``DEFAULT_MAX_PIXELS``)."""
    return _PIXEL_LIMIT.get()


def load_image(
    source: str | os.PathLike[str] | np.ndarray,
    name: str = "image",
    *,
    max_pixels: int | None = None,
    rgb: bool = False,
) -> np.ndarray:
    """Load an image file, or validate an image array, as uint8 grey or BGR.

    Parameters
    ----------
    source : str, PathLike or ndarray
        A file path, or an array of shape (H, W), (H, W, 1), (H, W, 3) or (H, W, 4) with dtype uint8,
        uint16 or float (values in [0, 1]). Colour arrays are taken as BGR(A), OpenCV's order, unless
        ``rgb=True``.
    name : str
        Argument name used in error messages (``"image1"``...).
    max_pixels : int, optional
        Files whose header announces more than ``max_pixels`` = width * height are refused before
        decoding. Not applied to arrays, which are already in memory. Default: the limit of the
        enclosing ``pixel_limit(...)`` block, else ``DEFAULT_MAX_PIXELS`` (100 MP).
    rgb : bool
        The array is RGB(A) (scikit-image, PIL, matplotlib): convert it to BGR. Files are always decoded
        to BGR and ignore this flag.

    Returns
    -------
    ndarray, uint8, of shape (H, W) or (H, W, 3) BGR
        A new array (never a view of ``source``). 16-bit values are mapped with ``round(v / 257)``
        (65535 -> 255), floats with ``round(v * 255)``; an alpha channel is dropped.

    Raises
    ------
    ImageError
        Missing file, a directory, an empty, truncated, unsupported or undecodable file, an image over
        ``max_pixels``; an array of the wrong shape or dtype, empty, with NaN or out-of-range floats.
    """
    if isinstance(source, np.ndarray):
        return _from_array(source, name, rgb)
    if isinstance(source, (str, os.PathLike)):
        limit = _PIXEL_LIMIT.get() if max_pixels is None else int(check_positive(max_pixels, "max_pixels"))
        return _from_file(Path(source), name, limit)
    raise ImageError(f"{name}: expected an image path or a numpy array, got {type(source).__name__}")


def to_gray(image: Any) -> np.ndarray:
    """Grey version of an image, converted once: (H, W) uint8.

    Parameters
    ----------
    image : ndarray or path
        Anything :func:`load_image` accepts; colour is taken as BGR. A (H, W) uint8 array is returned
        as is (no copy).
    """
    if isinstance(image, np.ndarray) and image.ndim == 2 and image.dtype == np.uint8 and image.size:
        return image
    loaded = load_image(image)
    if loaded.ndim == 2:
        return loaded
    return cv2.cvtColor(loaded, cv2.COLOR_BGR2GRAY)


def image_size(image: np.ndarray) -> tuple[int, int]:
    """``(width, height)`` in pixels of a (H, W) or (H, W, C) image array (the order Camera uses)."""
    is_image = isinstance(image, np.ndarray) and image.ndim in (2, 3)
    if not is_image or image.shape[0] == 0 or image.shape[1] == 0:
        found = f"shape {image.shape}" if isinstance(image, np.ndarray) else type(image).__name__
        raise ImageError(f"image: expected a non-empty array of shape (H, W) or (H, W, C), got {found}")
    return int(image.shape[1]), int(image.shape[0])


# ---------------------------------------------------------------------------------------- arrays
def read_image_size(source: str | Path, name: str = "image") -> tuple[int, int]:
    """(width, height) of an image file from its header, without decoding the pixels.

    Raises ImageError for the same missing / empty / unknown-format / malformed-header files that
    ``load_image`` refuses.
    """
    return _read_header(Path(source), name)[2]


def _from_array(image: np.ndarray, name: str, rgb: bool) -> np.ndarray:
    if image.ndim not in (2, 3) or (image.ndim == 3 and image.shape[2] not in (1, 3, 4)):
        raise ImageError(f"{name}: expected an image array of shape {_SHAPES}, got shape {image.shape}")
    if image.shape[0] == 0 or image.shape[1] == 0:
        raise ImageError(f"{name}: expected a non-empty image, got shape {image.shape}")
    if image.dtype == np.uint8:
        out = image
    elif image.dtype == np.uint16:
        # Fixed full-range mapping (not a per-image stretch) so that both images of a stereo pair
        # keep the same brightness relation, which block matching relies on.
        out = ((image.astype(np.uint32) + 128) // 257).astype(np.uint8)
    elif np.issubdtype(image.dtype, np.floating):
        finite = np.isfinite(image)
        if not finite.all():
            raise ImageError(f"{name}: expected finite pixel values, found {int((~finite).sum())} NaN or inf")
        low, high = float(image.min()), float(image.max())
        if low < 0.0 or high > 1.0:
            raise ImageError(f"{name}: expected float pixel values in [0, 1], found [{low:g}, {high:g}]")
        out = np.round(image.astype(np.float32) * 255.0).astype(np.uint8)
    else:
        raise ImageError(f"{name}: expected dtype uint8, uint16 or float in [0, 1], got {image.dtype}")
    if out.ndim == 3:
        channels = out.shape[2]
        if channels == 1:
            out = out[:, :, 0]
        elif rgb:
            code = cv2.COLOR_RGB2BGR if channels == 3 else cv2.COLOR_RGBA2BGR
            out = cv2.cvtColor(np.ascontiguousarray(out), code)
        elif channels == 4:
            out = out[:, :, :3]
    if out is image or not out.flags.c_contiguous or np.may_share_memory(out, image):
        out = np.array(out, order="C", copy=True)
    return out


# ----------------------------------------------------------------------------------------- files
def _read_header(p: Path, name: str) -> tuple[bytes, str, tuple[int, int]]:
    """The file's bytes, its format and its (width, height) from the header; ImageError otherwise."""
    if not p.exists():
        raise ImageError(f"{name}: file not found: {p}")
    if p.is_dir():
        raise ImageError(f"{name}: expected an image file, got a directory: {p}")
    try:
        data = p.read_bytes()
    except OSError as exc:
        raise ImageError(f"{name}: cannot read {p}: {exc.strerror or exc}") from None
    if not data:
        raise ImageError(f"{name}: file is empty (0 bytes): {p}")

    fmt = _sniff(data)
    if fmt is None:
        expected = _SUFFIX_FORMAT.get(p.suffix.lower())
        said = (
            f"is named {p.suffix} but its content is not {expected}" if expected else "has an unknown format"
        )
        raise ImageError(f"{name}: {p} {said} (starts with {data[:8]!r}); supported: {_SUPPORTED}")
    size = _header_size(fmt, data)
    if size is None or size[0] <= 0 or size[1] <= 0:
        message = f"{name}: {p}: malformed {fmt} header (no valid image size); corrupt or truncated file?"
        raise ImageError(message)
    return data, fmt, size


def _from_file(p: Path, name: str, max_pixels: int) -> np.ndarray:
    data, fmt, size = _read_header(p, name)
    width, height = size
    if width * height > max_pixels:
        raise ImageError(
            f"{name}: {p} is {width}x{height} = {width * height} pixels, "
            f"over the limit max_pixels={max_pixels}"
        )
    problem = _truncation(fmt, data)
    if problem:
        raise ImageError(f"{name}: {p} is truncated ({problem}; {len(data)} bytes)")

    try:
        decoded, messages = _decode_quietly(data)
    except cv2.error as exc:
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else "cv2.error"
        raise ImageError(f"{name}: cannot decode {p} as {fmt}: {reason}") from None
    if decoded is None or decoded.size == 0:
        detail = f": {'; '.join(messages)}" if messages else " (corrupt or unsupported variant)"
        raise ImageError(f"{name}: cannot decode {p} as {fmt}{detail}")
    damage = [message for message in messages if not _BENIGN_DECODER_MESSAGE.search(message)]
    if damage:
        # libjpeg decodes corrupt entropy data into grey or smeared blocks and only warns: refuse it.
        raise ImageError(f"{name}: {p} has corrupt {fmt} data ({damage[0]})")
    if decoded.shape[0] * decoded.shape[1] > max_pixels:  # header and content disagree: still refuse
        raise ImageError(
            f"{name}: {p} decodes to {decoded.shape[1]}x{decoded.shape[0]} pixels, "
            f"over the limit max_pixels={max_pixels}"
        )
    return _from_array(decoded, f"{name} ({p})", rgb=False)


#: Decoder warnings that leave the pixels intact (junk after the last scan, before the end marker).
_BENIGN_DECODER_MESSAGE = re.compile(r"extraneous bytes before marker 0xd9", re.IGNORECASE)
_DECODE_LOCK = threading.Lock()
#: OpenCV's own log lines start "[ WARN:0@0.147] global grfmt_png.cpp:792 readFromStreamOrBuffer ".
_OPENCV_LOG_PREFIX = re.compile(r"^\[\s*\w+:\d+@[\d.]+\]\s+global\s+\S+\s+\S+\s+")


def _decode_quietly(data: bytes) -> tuple[np.ndarray | None, list[str]]:
    """``cv2.imdecode`` with what libpng / libjpeg print on file descriptor 2 caught and returned.

    Those libraries write warnings ("Corrupt JPEG data: premature end of data segment") straight to
    the process's stderr, where they would bury our one-line error; here they become part of it.
    The lock keeps two threads from swapping descriptor 2 at once.
    """
    with _DECODE_LOCK, tempfile.TemporaryFile() as caught:
        sys.stderr.flush()
        saved = os.dup(2)
        os.dup2(caught.fileno(), 2)
        try:
            decoded = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), cv2.IMREAD_UNCHANGED)
        finally:
            os.dup2(saved, 2)
            os.close(saved)
        caught.seek(0)
        text = caught.read().decode("utf-8", errors="replace")
    messages = [_OPENCV_LOG_PREFIX.sub("", line).strip() for line in text.splitlines()]
    return decoded, [message for message in messages if message]


def _sniff(data: bytes) -> str | None:
    """Image format from the magic bytes, None when unknown (text, archives, ...)."""
    if data.startswith(b"\x89PNG\r\n\x1a\n"):
        return "PNG"
    if data.startswith(b"\xff\xd8\xff"):
        return "JPEG"
    if data[:4] in (b"II*\x00", b"MM\x00*", b"II+\x00", b"MM\x00+"):
        return "TIFF"
    if data.startswith(b"BM"):
        return "BMP"
    if data[:4] == b"RIFF" and data[8:12] == b"WEBP":
        return "WebP"
    if data[:6] in (b"GIF87a", b"GIF89a"):
        return "GIF"
    if re.match(rb"P[1-7]\s", data[:3]):
        return "PNM"
    if data.startswith(b"\x59\xa6\x6a\x95"):
        return "Sun raster"
    if data.startswith(b"\x00\x00\x00\x0cjP  \r\n\x87\n") or data.startswith(b"\xff\x4f\xff\x51"):
        return "JPEG 2000"
    if data[4:12] in (b"ftypavif", b"ftypavis"):
        return "AVIF"
    return None


def _u(data: bytes, offset: int, size: int, order: str) -> int | None:
    if offset < 0 or offset + size > len(data):
        return None
    return int.from_bytes(data[offset : offset + size], "big" if order == ">" else "little")


def _header_size(fmt: str, data: bytes) -> tuple[int, int] | None:
    """(width, height) read from the header alone, None when the header is malformed."""
    if fmt == "PNG":  # IHDR is the first chunk: width, height as big-endian uint32
        if data[12:16] != b"IHDR":
            return None
        return _pair(_u(data, 16, 4, ">"), _u(data, 20, 4, ">"))
    if fmt == "JPEG":
        return _jpeg_size(data)
    if fmt == "TIFF":
        return _tiff_size(data)
    if fmt == "BMP":
        if _u(data, 14, 4, "<") == 12:  # OS/2 BITMAPCOREHEADER: 16-bit sizes
            return _pair(_u(data, 18, 2, "<"), _u(data, 20, 2, "<"))
        if len(data) < 26:
            return None
        w, h = struct.unpack_from("<ii", data, 18)
        return w, abs(h)  # negative height = top-down rows
    if fmt == "WebP":
        chunk = data[12:16]
        if chunk == b"VP8 ":  # lossy: 14-bit sizes after the 3-byte frame tag and start code
            return _pair(_and(_u(data, 26, 2, "<"), 0x3FFF), _and(_u(data, 28, 2, "<"), 0x3FFF))
        if chunk == b"VP8L":  # lossless: 14 bits width - 1, 14 bits height - 1
            bits = _u(data, 21, 4, "<")
            return None if bits is None else ((bits & 0x3FFF) + 1, ((bits >> 14) & 0x3FFF) + 1)
        if chunk == b"VP8X":  # extended: 24-bit canvas width - 1, height - 1
            w, h = _u(data, 24, 3, "<"), _u(data, 27, 3, "<")
            return None if w is None or h is None else (w + 1, h + 1)
        return None
    if fmt == "GIF":
        return _pair(_u(data, 6, 2, "<"), _u(data, 8, 2, "<"))
    if fmt == "PNM":
        return _pnm_size(data)
    if fmt == "Sun raster":
        return _pair(_u(data, 4, 4, ">"), _u(data, 8, 4, ">"))
    if fmt == "JPEG 2000":
        if data.startswith(b"\xff\x4f"):  # raw codestream, SIZ segment: Xsiz - XOsiz, Ysiz - YOsiz
            xs, ys, xo, yo = (_u(data, 8 + 4 * i, 4, ">") for i in range(4))
            return None if None in (xs, ys, xo, yo) else (xs - xo, ys - yo)
        at = data.find(b"ihdr", 0, 4096)  # JP2 box: height then width
        return None if at < 0 else _pair(_u(data, at + 8, 4, ">"), _u(data, at + 4, 4, ">"))
    if fmt == "AVIF":
        at = data.find(b"ispe", 0, 65536)  # image spatial extents property: version/flags, w, h
        return None if at < 0 else _pair(_u(data, at + 8, 4, ">"), _u(data, at + 12, 4, ">"))
    return None


def _pair(w: int | None, h: int | None) -> tuple[int, int] | None:
    return None if w is None or h is None else (w, h)


def _and(value: int | None, mask: int) -> int | None:
    return None if value is None else value & mask


def _jpeg_size(data: bytes) -> tuple[int, int] | None:
    # Walk the marker segments up to the first SOFn (baseline, progressive, lossless...).
    i = 2
    while i + 4 <= len(data):
        if data[i] != 0xFF:
            return None
        marker = data[i + 1]
        if marker == 0xFF:  # fill byte
            i += 1
            continue
        if marker in (0x01, 0xD8) or 0xD0 <= marker <= 0xD7:  # markers without a length
            i += 2
            continue
        if marker in (0xD9, 0xDA):  # end of image or start of scan before any frame header
            return None
        if 0xC0 <= marker <= 0xCF and marker not in (0xC4, 0xC8, 0xCC):
            h, w = _u(data, i + 5, 2, ">"), _u(data, i + 7, 2, ">")
            return _pair(w, h)
        length = _u(data, i + 2, 2, ">")
        if not length or length < 2:
            return None
        i += 2 + length
    return None


def _tiff_size(data: bytes) -> tuple[int, int] | None:
    order = "<" if data[:2] == b"II" else ">"
    big = _u(data, 2, 2, order) == 43  # BigTIFF: 8-byte offsets and counts, 20-byte entries
    offset = _u(data, 8, 8, order) if big else _u(data, 4, 4, order)
    if offset is None:
        return None
    count = _u(data, offset, 8 if big else 2, order)
    if count is None:
        return None
    first, step = offset + (8 if big else 2), (20 if big else 12)
    found: dict[int, int] = {}
    for n in range(min(count, 4096)):
        entry = first + n * step
        tag, kind = _u(data, entry, 2, order), _u(data, entry + 2, 2, order)
        if tag is None:
            return None
        if tag in (256, 257):  # ImageWidth, ImageLength; SHORT (3), LONG (4) or LONG8 (16)
            width = {3: 2, 4: 4, 16: 8}.get(kind or 0)
            if width is None:
                return None
            value = _u(data, entry + (12 if big else 8), width, order)
            if value is None:
                return None
            found[tag] = value
            if len(found) == 2:
                return found[256], found[257]
    return None


def _pnm_size(data: bytes) -> tuple[int, int] | None:
    head = data[:4096]
    if head[1:2] == b"7":  # PAM: "WIDTH w" / "HEIGHT h" lines up to ENDHDR
        w, h = re.search(rb"\nWIDTH\s+(\d+)", head), re.search(rb"\nHEIGHT\s+(\d+)", head)
        return None if not w or not h else (int(w.group(1)), int(h.group(1)))
    tokens = re.sub(rb"#[^\n]*", b" ", head[2:]).split()
    if len(tokens) < 2 or not tokens[0].isdigit() or not tokens[1].isdigit():
        return None
    return int(tokens[0]), int(tokens[1])


def _truncation(fmt: str, data: bytes) -> str | None:
    """Why a PNG or JPEG looks cut short (decoders half-fill such images), None when complete."""
    if fmt == "PNG":
        # The IEND chunk ends every PNG; tolerate a little trailing junk after it.
        if b"IEND" not in data[-4096:]:
            return "no IEND chunk at the end"
    elif fmt == "JPEG":
        # Entropy-coded data stuffs every 0xFF with 0x00, so 0xFFDA / 0xFFD9 only occur as markers:
        # a complete file has an end-of-image marker after its last start-of-scan (also with an EXIF
        # thumbnail before the main image, or further images appended after it, as in MPO files).
        last_scan = data.rfind(b"\xff\xda")
        if last_scan < 0:
            return "no start-of-scan marker"
        if data.rfind(b"\xff\xd9") < last_scan:
            return "no end-of-image marker 0xFFD9 after the last scan"
    return None
