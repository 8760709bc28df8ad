"""`semnav.System`: the SLAM core behind a small Python API.

source = semnav.open_source("data/sample")
system = semnav.System(source.camera)
for frame in source.frames(): system.track(frame)
"""

from __future__ import annotations

import logging
import time
from pathlib import Path
from typing import Any

import numpy as np

from semnav.config import CameraConfig, SystemConfig, resolve_camera
from semnav.errors import ConfigError, OutputError, SourceError
from semnav.outputs import check_output_file
from semnav.sources.frame import FrameError, RGBDFrame

core_log = logging.getLogger("semnav.core")
_LEVELS = (logging.DEBUG, logging.INFO, logging.WARNING, logging.ERROR)


def forward_core_log() -> None:
    """Hands the C++ core's buffered log lines to Python's logging ("semnav.core")."""
    from semnav import _core

    for level, message in _core.drain_log():
        core_log.log(_LEVELS[min(max(level, 0), 3)], message)


class System:
    """RGB-D SLAM on one camera. `track` is thread-safe to call from one thread at a time."""

    def __init__(self, camera: CameraConfig | str | Path, config: SystemConfig | None = None):
        from semnav import _core

        self.camera = camera if isinstance(camera, CameraConfig) else resolve_camera(camera)
        self.config = config or SystemConfig()
        # The core logs what Python's logging would show: -v reaches its info lines.
        _core.set_log_level(1 if core_log.isEnabledFor(logging.INFO) else 2)
        core_config = self.config.to_core(self.camera)
        try:
            self._core = _core.System(core_config)
        except ValueError as error:  # a vocabulary file that does not load
            raise ConfigError(f"places.vocabulary: {error}") from None

    def track(self, frame: RGBDFrame | FrameError) -> Any:
        """Tracks one frame (a FrameError is counted as skipped). Returns `_core.TrackResult`
        (state, T_w_c, new_keyframe, inliers, reason) or None for a skipped frame."""
        if isinstance(frame, FrameError):
            self._core.skip_frame(frame.timestamp)
            return None
        if not isinstance(frame, RGBDFrame):
            raise SourceError(
                f"track() takes an RGBDFrame or FrameError, got {type(frame).__name__}"
            )
        rgb = np.ascontiguousarray(frame.rgb)
        depth = np.ascontiguousarray(frame.depth)
        if rgb.dtype != np.uint8 or rgb.ndim != 3 or rgb.shape[2] != 3:
            raise SourceError(
                f"frame {frame.index}: rgb must be uint8 (H, W, 3), got {rgb.dtype} {rgb.shape}"
            )
        if depth.dtype not in (np.float32, np.float64):
            raise SourceError(
                f"frame {frame.index}: depth must be float metres, got {depth.dtype} "
                "(raw sensor units? semnav.sources.frame.depth_to_metres converts them)"
            )
        depth = depth.astype(np.float32, copy=False)
        if depth.ndim != 2:
            raise SourceError(f"frame {frame.index}: depth must be (H, W), got {depth.shape}")
        if rgb.size == 0:
            raise SourceError(f"frame {frame.index}: empty image")
        try:
            return self._core.track(float(frame.timestamp), rgb, depth)
        except ValueError as error:
            raise SourceError(f"frame {frame.index}: {error}") from None
        finally:
            forward_core_log()

    def add_labels(
        self, keyframe_id: int, labels: np.ndarray, confidence: np.ndarray | None = None
    ) -> bool:
        """Label fusion: the segmentation of keyframe `keyframe_id` (labels uint8 (H, W) at the
        camera's size, 255 = none; confidence float32 (H, W) or None) votes for the classes of
        the map points it observes. Thread-safe with `track` (runs without the GIL). False if
        the keyframe was culled meanwhile."""
        if int(keyframe_id) < 0:
            raise SourceError(f"keyframe id {keyframe_id}: must be >= 0")
        labels = np.ascontiguousarray(labels)
        if labels.dtype != np.uint8 or labels.shape != (self.camera.height, self.camera.width):
            raise SourceError(
                f"labels must be uint8 ({self.camera.height}, {self.camera.width}), "
                f"got {labels.dtype} {labels.shape}"
            )
        if confidence is not None:
            confidence = np.ascontiguousarray(confidence, dtype=np.float32)
            if confidence.shape != labels.shape:
                raise SourceError(
                    f"confidence {confidence.shape} differs from labels {labels.shape}"
                )
            if not np.all((confidence >= 0) & (confidence <= 1)):
                raise SourceError("confidence must lie in [0, 1] (no NaN)")
        try:
            return self._core.add_labels(int(keyframe_id), labels, confidence)
        except ValueError as error:
            raise SourceError(f"keyframe {keyframe_id}: {error}") from None

    def set_dynamic_classes(self, classes: list[int]) -> None:
        """Class ids that move (the class table's `dynamic`): map points labelled with one are
        kept out of tracking and bundle adjustment."""
        self._core.set_dynamic_classes([int(c) for c in classes if 0 <= int(c) < 255])

    def map_points(self) -> dict[str, np.ndarray]:
        """Every map point: id (N,), xyz (N, 3) world metres, label (N,) uint8 (255 = none
        yet), votes (N,) total vote weight, observations (N,)."""
        return self._core.map_points()

    def finish(self) -> None:
        """Waits until local mapping has processed every keyframe (call before saving)."""
        self._core.finish()
        forward_core_log()

    def trajectory(self, map_id: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(timestamps (N,), T_w_c (N, 4, 4)) of the tracked frames posed in a map of the
        atlas: by default the main map (the one the others were merged into, or the largest)."""
        return self._core.trajectory(map_id)

    def keyframe_trajectory(self, map_id: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(timestamps, T_w_c) of the keyframes of a map (default: the main map)."""
        return self._core.keyframe_trajectory(map_id)

    def main_map(self) -> int:
        """The id of the map with most tracked frames (trajectory.txt's)."""
        return int(self._core.main_map())

    def maps(self) -> list[dict[str, int]]:
        """The atlas's maps that were not merged away: id, keyframes, frames; main map first."""
        return self._core.maps()

    def events(self) -> list[dict[str, Any]]:
        """Tracking and atlas events in order: kind (tracking_lost, relocalised, map_created,
        maps_merged, loop_closed), timestamp, frame, map (and merged_map, detail)."""
        return self._core.events()

    def frame_states(self) -> list[str]:
        return self._core.frame_states()

    def save_trajectory(self, path: str | Path, map_id: int | None = None) -> None:
        """TUM file of the tracked frames of a map (default: the main map), written atomically."""
        self._save(lambda p: self._core.save_trajectory(p, map_id), path)

    def save_keyframe_trajectory(self, path: str | Path) -> None:
        self._save(self._core.save_keyframe_trajectory, path)

    def save_map(self, path: str | Path) -> dict[str, Any]:
        """Saves the atlas (keyframes, points, maps) atomically, after finishing mapping;
        returns the file's header (keyframes, points, bytes) and the time taken."""
        self.finish()
        start = time.perf_counter()
        info = self._save(self._core.save_map, path)
        return {
            **info,
            "path": str(path),
            "save_ms": round(1000 * (time.perf_counter() - start), 1),
        }

    def load_map(self, path: str | Path) -> dict[str, Any]:
        """Loads a map saved with save_map before the first frame; tracking relocalises
        against it. Refuses a damaged file or one made with another vocabulary or camera."""
        path = Path(path)
        if not path.is_file():
            raise SourceError(f"map {path}: no such file")
        start = time.perf_counter()
        try:
            info = self._core.load_map(str(path))
        except ValueError as error:
            raise SourceError(str(error)) from None
        finally:
            forward_core_log()
        return {
            **info,
            "path": str(path),
            "load_ms": round(1000 * (time.perf_counter() - start), 1),
        }

    @staticmethod
    def _save(write: Any, path: str | Path) -> Any:
        path = Path(path)
        check_output_file(path)
        try:
            return write(str(path))
        except RuntimeError as error:
            raise OutputError(f"{path}: cannot write ({error})") from None

    def stats(self) -> dict[str, Any]:
        return self._core.stats()
