"""Picks the reader for a source: a sequence folder by its layout, a RealSense recording by
its suffix, or a live camera by name (realsense[:SERIAL], oak[:ID], openni2[:URI])."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from semnav.config import CameraConfig
from semnav.errors import ConfigError, SourceError
from semnav.sources.frame import Source
from semnav.sources.sevenscenes import SevenScenesSource
from semnav.sources.tum import TumSource

CAMERAS = ("realsense", "oak", "openni2")
RECORDING_SUFFIXES = (".bag", ".db3")


def is_stream(spec: str | Path) -> bool:
    """Whether `spec` names a camera or a recording rather than a folder."""
    text = str(spec)
    return text.split(":", 1)[0] in CAMERAS or Path(text).suffix.lower() in RECORDING_SUFFIXES


def open_source(
    path: str | Path,
    camera: str | Path | CameraConfig | None = None,
    reconnect: bool = False,
) -> Any:
    """A reader for `path`: TUM RGB-D or 7-Scenes folder (`camera`: preset name, YAML file or
    CameraConfig, overrides the folder's camera.yaml), a RealSense .bag / .db3 recording, or
    a live camera ("realsense", "realsense:SERIAL", "oak", "oak:ID", "openni2"). Cameras and
    recordings bring their own intrinsics; `reconnect` waits for an unplugged camera."""
    text = str(path)
    if is_stream(text):
        if camera is not None:
            raise ConfigError(
                f"{text}: a camera or recording reports its own intrinsics; drop --camera"
            )
        kind, _, which = text.partition(":")
        if Path(text).suffix.lower() in RECORDING_SUFFIXES and kind not in CAMERAS:
            from semnav.sources.realsense import RealSenseSource

            return RealSenseSource(path=text)
        if kind == "realsense":
            from semnav.sources.realsense import RealSenseSource

            return RealSenseSource(serial=which or None, reconnect=reconnect)
        if kind == "oak":
            from semnav.sources.oak import OakSource

            return OakSource(which or None, reconnect=reconnect)
        from semnav.sources.openni2 import OpenNI2Source

        return OpenNI2Source(which or None, reconnect=reconnect)
    root = Path(path)
    if not root.is_dir():
        raise SourceError(
            f"{root}: sequence folder not found (a source is a TUM RGB-D or 7-Scenes folder, "
            "a RealSense .bag / .db3 recording, or a camera: realsense, oak, openni2)"
        )
    if any((root / name).is_file() for name in ("associations.txt", "rgb.txt")):
        return TumSource(root, camera)
    if any(root.glob("frame-*.color.png")):
        return SevenScenesSource(root, camera)
    raise SourceError(
        f"{root}: neither a TUM RGB-D folder (rgb.txt / associations.txt) "
        "nor a 7-Scenes folder (frame-XXXXXX.color.png)"
    )


__all__ = ["CAMERAS", "Source", "is_stream", "open_source"]
