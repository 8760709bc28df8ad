"""The frame type every source yields and the shared folder-reading machinery."""

from __future__ import annotations

import logging
from collections import deque
from collections.abc import Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from semnav.config import CameraConfig, resolve_camera
from semnav.errors import SourceError
from semnav.sources.registration import DepthRegistration

log = logging.getLogger("semnav.sources")


@dataclass(frozen=True)
class RGBDFrame:
    """One RGB-D frame: `rgb` uint8 (H, W, 3) RGB, `depth` float32 metres (H, W), 0 = unknown."""

    index: int
    timestamp: float
    rgb: np.ndarray
    depth: np.ndarray


@dataclass(frozen=True)
class FrameError:
    """A frame that could not be read; the run skips it, warns and counts it."""

    index: int
    timestamp: float
    message: str


@dataclass(frozen=True)
class FrameFiles:
    timestamp: float
    rgb: Path
    depth: Path


def depth_to_metres(raw: np.ndarray, camera: CameraConfig) -> np.ndarray:
    """Raw depth (uint16 units or float32 metres) to float32 metres with invalid values at 0."""
    if raw.dtype == np.float32:
        depth = raw.copy()
        depth[~np.isfinite(depth)] = 0.0
        depth[depth < 0] = 0.0
        return depth
    invalid = np.isin(raw, camera.invalid_depth)
    with np.errstate(over="ignore", invalid="ignore"):  # absurd scales are diagnosed per run
        depth = raw.astype(np.float32) * np.float32(camera.depth_correction / camera.depth_scale)
    depth[~np.isfinite(depth)] = 0.0
    depth[invalid] = 0.0
    return depth


class Source:
    """A sequence of timestamped colour/depth file pairs with a camera and optional ground truth.

    Subclasses fill `_files` (sorted, strictly increasing timestamps), `camera` and
    `groundtruth_path`. Iteration decodes ahead on worker threads (decoding releases the GIL).
    """

    name: str = "source"

    def __init__(self, root: str | Path, camera: str | Path | CameraConfig | None = None) -> None:
        self.root = Path(root)
        if not self.root.is_dir():
            raise SourceError(f"{self.root}: sequence folder not found")
        self._files: list[FrameFiles] = []
        self.groundtruth_path: Path | None = None
        self.camera = self._resolve_camera(camera)
        self._registration = (
            DepthRegistration(self.camera) if self.camera.depth_camera is not None else None
        )

    def _resolve_camera(self, camera: str | Path | CameraConfig | None) -> CameraConfig:
        if isinstance(camera, CameraConfig):
            return camera
        if camera is not None:
            return resolve_camera(camera)
        own = self.root / "camera.yaml"
        if own.is_file():
            return resolve_camera(own)
        if own.exists() or own.is_symlink():
            raise SourceError(f"{own}: not a regular file (or a broken link)")
        raise SourceError(
            f"{self.root}: no camera.yaml in the folder and no --camera given; "
            "name a preset (tum_fr1, tum_fr2, tum_fr3, 7scenes) or a camera YAML file"
        )

    def __len__(self) -> int:
        return len(self._files)

    @property
    def timestamps(self) -> list[float]:
        return [f.timestamp for f in self._files]

    def read(self, index: int) -> RGBDFrame | FrameError:
        """Decodes frame `index`, or describes why it cannot be used."""
        from semnav import _core

        files = self._files[index]
        try:
            rgb = _core.read_rgb(str(files.rgb))
            raw = _core.read_depth_raw(str(files.depth))
        except ValueError as error:
            return FrameError(index, files.timestamp, str(error))
        cam = self.camera
        if rgb.shape[:2] != (cam.height, cam.width):
            return FrameError(
                index,
                files.timestamp,
                f"{files.rgb}: image is {rgb.shape[1]}x{rgb.shape[0]}, "
                f"camera is {cam.width}x{cam.height}",
            )
        if raw.shape != rgb.shape[:2]:
            return FrameError(
                index,
                files.timestamp,
                f"{files.depth}: depth is {raw.shape[1]}x{raw.shape[0]}, "
                f"colour is {rgb.shape[1]}x{rgb.shape[0]}",
            )
        depth = depth_to_metres(raw, cam)
        if self._registration is not None:
            depth = self._registration.apply(depth)
        return RGBDFrame(index, files.timestamp, rgb, depth)

    def frames(
        self, max_frames: int | None = None, prefetch: int = 4
    ) -> Iterator[RGBDFrame | FrameError]:
        """Frames in order; `prefetch` frames are decoded ahead on two threads."""
        count = len(self) if max_frames is None else min(max_frames, len(self))
        if prefetch <= 0:
            for i in range(count):
                yield self.read(i)
            return
        with ThreadPoolExecutor(max_workers=2, thread_name_prefix="semnav-decode") as pool:
            pending: deque[Future[RGBDFrame | FrameError]] = deque()
            next_index = 0
            while next_index < count and len(pending) < prefetch:
                pending.append(pool.submit(self.read, next_index))
                next_index += 1
            while pending:
                result = pending.popleft().result()
                if next_index < count:
                    pending.append(pool.submit(self.read, next_index))
                    next_index += 1
                yield result


def check_increasing(stamps: list[float], where: list[str]) -> None:
    """Raises SourceError at the first duplicate or decreasing timestamp."""
    for i in range(1, len(stamps)):
        if stamps[i] == stamps[i - 1]:
            raise SourceError(f"{where[i]}: duplicate timestamp {stamps[i]:.6f}")
        if stamps[i] < stamps[i - 1]:
            raise SourceError(
                f"{where[i]}: timestamps not sorted ({stamps[i]:.6f} after {stamps[i - 1]:.6f})"
            )
