"""On-disk feature cache: each image's keypoints and descriptors computed once, reused by every pair.

Every detector is stored alike (the learned detectors' float descriptors as SIFT's), with the input
image's size, which LightGlue needs besides the keypoints and descriptors to match them.

An entry is keyed by the SHA-256 of the image file's bytes and by the feature settings (detector,
budget, working resolution), so a renamed copy hits and an edited image misses. Entries are written
to a temporary file in the same folder and moved into place with ``os.replace``, which is atomic on
POSIX file systems (and on NFS for a rename within one folder): concurrent writers of the same entry
write the same bytes and the last rename wins, and a reader never sees half a file. The folder can
therefore be shared by every worker of a cluster.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from epipolar.config import AnalyzeOptions
from epipolar.features import Features, detect
from epipolar.io.image_files import check_image_file
from epipolar.io.images import current_pixel_limit, load_gray, load_image

#: Bump when the stored layout or the detection code changes in a way that alters features.
CACHE_VERSION = 3


@dataclass(frozen=True)
class FeatureSettings:
    """The options that determine an image's features (the rest of AnalyzeOptions does not)."""

    detector: str = "orb"
    max_features: int = 4000
    max_image_side: int | None = None

    @classmethod
    def from_options(cls, options: AnalyzeOptions) -> FeatureSettings:
        return cls(options.features, options.max_features, options.max_image_side)

    @property
    def tag(self) -> str:
        """Folder name of these settings in the cache, e.g. ``orb-4000-full-v1``."""
        side = "full" if self.max_image_side is None else str(self.max_image_side)
        return f"{self.detector}-{self.max_features}-{side}-v{CACHE_VERSION}"


def file_digest(path: str | Path) -> str:
    """SHA-256 hex digest of a file's bytes."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


class FeatureCache:
    """Features stored under ``root/<settings tag>/<digest[:2]>/<digest>.npz``."""

    def __init__(self, root: str | Path, settings: FeatureSettings) -> None:
        self.root = Path(root)
        self.settings = settings

    def path(self, digest: str) -> Path:
        return self.root / self.settings.tag / digest[:2] / f"{digest}.npz"

    def load(self, digest: str) -> tuple[Features, tuple[int, int]] | None:
        """The cached features and image size (width, height), or None when absent or unreadable."""
        try:
            with np.load(self.path(digest), allow_pickle=False) as data:
                meta = json.loads(bytes(data["meta"]).decode("utf-8"))
                # The image size is what a learned matcher (LightGlue) normalizes the points by.
                size = (int(meta["size"][0]), int(meta["size"][1]))
                features = Features(
                    data["pts"],
                    data["descriptors"],
                    data["responses"],
                    data["sizes"],
                    meta["detector"],
                    tuple(float(s) for s in meta["scale"]),
                    size,
                )
        except (OSError, KeyError, ValueError, IndexError, TypeError, zipfile.BadZipFile):
            return None
        if meta.get("settings") != self.settings.tag:
            return None
        return features, size

    def store(self, digest: str, features: Features, size: tuple[int, int]) -> None:
        target = self.path(digest)
        target.parent.mkdir(parents=True, exist_ok=True)
        meta = {
            "detector": features.detector,
            "settings": self.settings.tag,
            "size": list(size),
            "scale": list(features.scale),
        }
        fd, temp = tempfile.mkstemp(prefix=f".{digest[:16]}-", suffix=".tmp", dir=target.parent)
        try:
            with os.fdopen(fd, "wb") as handle:
                np.savez(
                    handle,
                    pts=features.pts,
                    descriptors=features.descriptors,
                    responses=features.responses,
                    sizes=features.sizes,
                    meta=np.frombuffer(json.dumps(meta).encode("utf-8"), dtype=np.uint8),
                )
                handle.flush()
                os.fsync(handle.fileno())
            os.replace(temp, target)
        except BaseException:
            Path(temp).unlink(missing_ok=True)
            raise

    def features_of(
        self, path: str | Path, mask: str | Path | None = None
    ) -> tuple[str, tuple[int, int], bool]:
        """Make sure the image's features are cached: ``(digest, (width, height), computed)``.

        ``computed`` is True when this call ran the detector (a cache miss). With a ``mask`` file
        (``epipolar.io.masks``) the key is the digest of both files' digests: another mask, other
        features.
        """
        # Before hashing: a FIFO would block the read forever, a multi-GB non-image is not hashed.
        check_image_file(Path(path), "image", current_pixel_limit())
        try:
            digest = file_digest(path)
        except OSError:
            load_image(path, "image")  # raises the loader's one-line ImageError (missing, unreadable)
            raise
        if mask is not None:
            digest = hashlib.sha256(f"{digest}:{file_digest(mask)}".encode()).hexdigest()
        cached = self.load(digest)
        if cached is not None:
            return digest, cached[1], False
        from epipolar.io.masks import load_mask, working_mask
        from epipolar.twoview import working_copy, working_size  # the working image analyze() uses

        side = self.settings.max_image_side
        image = load_gray(path, "image", needed=lambda whole: working_size(whole, side))
        size = image.size
        gray, scale = working_copy(image, side)
        use = working_mask(load_mask(mask, f"mask of {Path(path).name}", size), gray.shape)
        features = detect(gray, self.settings.detector, self.settings.max_features, scale=scale, mask=use)
        self.store(digest, features, size)
        return digest, size, True
