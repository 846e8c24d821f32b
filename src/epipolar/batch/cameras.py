"""Which camera took which image of a batch: one camera for all, or a map file naming each image's.

A map file is JSON or YAML: a mapping from image name (as in the pair list) to either a calibration
file (path relative to the map file; any format ``epipolar.io.calibration.load_camera`` reads;
``file#name`` picks one camera of a multi-camera file, which is refused without it) or inline
intrinsics ``{fx, fy, cx, cy[, dist, width, height, model]}`` (``model``: ``pinhole`` or
``fisheye``). The key ``"*"`` is the camera of every image not listed. Without any camera the batch
is uncalibrated (F and H only).
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from epipolar.camera import Camera
from epipolar.errors import CalibrationError, InputError
from epipolar.io.text import read_text

_INLINE = {"fx", "fy", "cx", "cy", "dist", "width", "height", "model"}


@dataclass(frozen=True)
class CameraSet:
    """Cameras of a batch: ``per_image`` by image name, ``default`` for the others (None: uncalibrated)."""

    default: Camera | None = None
    per_image: dict[str, Camera] = field(default_factory=dict)

    def camera_of(self, name: str) -> Camera | None:
        return self.per_image.get(name, self.default)

    def check_covers(self, names: list[str]) -> None:
        """Refuse a map that calibrates some images and leaves others without a camera."""
        if self.default is not None or not self.per_image:
            return
        missing = [n for n in names if n not in self.per_image]
        if missing:
            more = f" (and {len(missing) - 1} more)" if len(missing) > 1 else ""
            raise InputError(
                f"cameras: no camera for image {missing[0]!r}{more}; list it or add a '*' default"
            )


def load_camera_map(path: str | Path) -> CameraSet:
    """Read a camera map file (see the module docstring)."""
    p = Path(path)
    text = read_text(p, "cameras")
    try:
        tree = json.loads(text) if p.suffix.lower() == ".json" else yaml.safe_load(text)
    except (ValueError, yaml.YAMLError) as exc:
        raise InputError(f"cameras: {p} is not valid JSON / YAML: {str(exc).splitlines()[0]}") from None
    if not isinstance(tree, Mapping) or not tree:
        raise InputError(f"cameras: expected a mapping 'image name: camera' in {p}")
    cameras: dict[str, Camera] = {}
    loaded: dict[Path, Camera] = {}
    for name, value in tree.items():
        if isinstance(value, str):
            file = (p.parent / value).resolve()
            if file not in loaded:
                loaded[file] = _camera_of_file(file, p, str(name))
            cameras[str(name)] = loaded[file]
        elif isinstance(value, Mapping):
            cameras[str(name)] = _inline(value, p, str(name))
        else:
            raise InputError(
                f"cameras: {p}: {name!r}: expected a calibration file name or {{fx, fy, cx, cy}}, "
                f"got {type(value).__name__}"
            )
    default = cameras.pop("*", None)
    return CameraSet(default, cameras)


def _camera_of_file(file: Path, p: Path, name: str) -> Camera:
    """The camera a map entry names; a multi-camera file must say which (``file#name``)."""
    from epipolar.io.calibration import read_calibration, split_selector

    path, which = split_selector(file)
    calibration = read_calibration(path)
    if which is None and len(calibration.cameras) > 1:
        names = ", ".join(calibration.names)
        raise InputError(
            f"cameras: {p}: {name!r}: {path.name} holds {len(calibration.cameras)} cameras ({names}); "
            f"name one, e.g. {path.name}#{calibration.names[0]}"
        )
    return calibration.camera(which)


def _inline(value: Mapping[str, Any], p: Path, name: str) -> Camera:
    unknown = sorted(set(map(str, value)) - _INLINE)
    missing = sorted({"fx", "fy", "cx", "cy"} - set(map(str, value)))
    if unknown or missing:
        problem = f"unknown key(s) {', '.join(unknown)}" if unknown else f"missing {', '.join(missing)}"
        raise CalibrationError(
            f"cameras: {p}: {name!r}: {problem}; expected fx, fy, cx, cy[, dist, width, height, model]"
        )
    size = (value["width"], value["height"]) if "width" in value and "height" in value else None
    return Camera.from_intrinsics(
        value["fx"],
        value["fy"],
        value["cx"],
        value["cy"],
        dist=value.get("dist"),
        image_size=size,
        name=name,
        model=str(value.get("model", "pinhole")),
    )
