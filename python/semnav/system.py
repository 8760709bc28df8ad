"""`semnav.System`: the SLAM core behind a small Python API.

source = semnav.open_source("data/sample")
system = semnav.System(source.camera)
for frame in source.frames(): system.track(frame)
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from semnav.config import CameraConfig, SystemConfig, resolve_camera
from semnav.errors import SourceError
from semnav.sources.frame import FrameError, RGBDFrame


class System:
    """RGB-D SLAM on one camera. `track` is thread-safe to call from one thread at a time."""

    def __init__(self, camera: CameraConfig | str | Path, config: SystemConfig | None = None):
        from semnav import _core

        self.camera = camera if isinstance(camera, CameraConfig) else resolve_camera(camera)
        self.config = config or SystemConfig()
        self._core = _core.System(self.config.to_core(self.camera))

    def track(self, frame: RGBDFrame | FrameError) -> Any:
        """Tracks one frame (a FrameError is counted as skipped). Returns `_core.TrackResult`
        (state, T_w_c, new_keyframe, inliers, reason) or None for a skipped frame."""
        if isinstance(frame, FrameError):
            self._core.skip_frame(frame.timestamp)
            return None
        rgb = np.ascontiguousarray(frame.rgb)
        depth = np.ascontiguousarray(frame.depth, dtype=np.float32)
        if rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3:
            raise SourceError(
                f"frame {frame.index}: rgb must be uint8 (H, W, 3), got {rgb.dtype} {rgb.shape}"
            )
        if depth.ndim != 2:
            raise SourceError(f"frame {frame.index}: depth must be (H, W), got {depth.shape}")
        try:
            return self._core.track(float(frame.timestamp), rgb, depth)
        except ValueError as error:
            raise SourceError(f"frame {frame.index}: {error}") from None

    def finish(self) -> None:
        """Waits until local mapping has processed every keyframe (call before saving)."""
        self._core.finish()

    def trajectory(self) -> tuple[np.ndarray, np.ndarray]:
        """(timestamps (N,), T_w_c (N, 4, 4)) of every tracked frame."""
        return self._core.trajectory()

    def keyframe_trajectory(self) -> tuple[np.ndarray, np.ndarray]:
        return self._core.keyframe_trajectory()

    def frame_states(self) -> list[str]:
        return self._core.frame_states()

    def save_trajectory(self, path: str | Path) -> None:
        self._core.save_trajectory(str(path))

    def save_keyframe_trajectory(self, path: str | Path) -> None:
        self._core.save_keyframe_trajectory(str(path))

    def stats(self) -> dict[str, Any]:
        return self._core.stats()
