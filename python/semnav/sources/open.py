"""Picks the reader for a sequence folder by its layout."""

from __future__ import annotations

from pathlib import Path

from semnav.config import CameraConfig
from semnav.errors import SourceError
from semnav.sources.frame import Source
from semnav.sources.sevenscenes import SevenScenesSource
from semnav.sources.tum import TumSource


def open_source(path: str | Path, camera: str | Path | CameraConfig | None = None) -> Source:
    """A TUM RGB-D or 7-Scenes reader for `path`; `camera` (preset name, YAML file or
    CameraConfig) overrides the folder's camera.yaml."""
    root = Path(path)
    if not root.is_dir():
        raise SourceError(f"{root}: sequence folder not found")
    if any((root / name).is_file() for name in ("associations.txt", "rgb.txt")):
        return TumSource(root, camera)
    if any(root.glob("frame-*.color.png")):
        return SevenScenesSource(root, camera)
    raise SourceError(
        f"{root}: neither a TUM RGB-D folder (rgb.txt / associations.txt) "
        "nor a 7-Scenes folder (frame-XXXXXX.color.png)"
    )
