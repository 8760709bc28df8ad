"""Runs a source through the System and writes the run's output folder."""

from __future__ import annotations

import json
import logging
import platform
import resource
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from semnav._version import __version__
from semnav.config import SystemConfig, dump_config
from semnav.sources.frame import FrameError, Source
from semnav.system import System

log = logging.getLogger("semnav")

ProgressCallback = Callable[[int, int, str, float], None]  # done, total, state, frames/s


@dataclass
class RunOutputs:
    folder: Path
    trajectory: Path
    keyframes: Path
    config: Path
    report: Path
    groundtruth: Path | None
    summary: dict[str, Any]


def write_json(path: Path, data: dict[str, Any]) -> None:
    """Writes through a temporary file and a rename, so a crash never leaves half a file."""
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=2))
    tmp.replace(path)


def summarize_timings(samples: dict[str, list[float]]) -> dict[str, dict[str, float]]:
    out = {}
    for stage, values in samples.items():
        v = np.asarray(values, dtype=np.float64)
        out[stage] = {
            "count": int(v.size),
            "median_ms": float(np.median(v)),
            "p95_ms": float(np.percentile(v, 95)),
            "max_ms": float(v.max()),
        }
    return out


def run_sequence(
    source: Source,
    out: str | Path,
    config: SystemConfig | None = None,
    max_frames: int | None = None,
    progress: ProgressCallback | None = None,
    realtime: bool = False,
) -> RunOutputs:
    """Tracks every frame of `source` and writes to `out`: trajectory.txt (all tracked
    frames, TUM format), keyframes.txt, config.yaml and report.json. With `realtime`, frames
    are fed no faster than their timestamps (a recording replayed as if live); otherwise as
    fast as they decode."""
    config = config or SystemConfig()
    folder = Path(out)
    folder.mkdir(parents=True, exist_ok=True)
    system = System(source.camera, config)
    total = len(source) if max_frames is None else min(max_frames, len(source))
    skipped: list[dict[str, Any]] = []
    lost_reasons: dict[str, int] = {}
    start = time.perf_counter()
    done = 0
    state = "not_initialized"
    first_stamp: float | None = None
    for item in source.frames(max_frames=max_frames):
        if realtime:
            first_stamp = item.timestamp if first_stamp is None else first_stamp
            wait = (item.timestamp - first_stamp) - (time.perf_counter() - start)
            if wait > 0:
                time.sleep(wait)
        if isinstance(item, FrameError):
            log.warning("skipping frame %d: %s", item.index, item.message)
            skipped.append(
                {"index": item.index, "timestamp": item.timestamp, "error": item.message}
            )
            system.track(item)
        else:
            result = system.track(item)
            state = result.state
            if result.reason:
                lost_reasons[result.reason] = lost_reasons.get(result.reason, 0) + 1
        done += 1
        if progress:
            elapsed = time.perf_counter() - start
            progress(done, total, state, done / elapsed if elapsed > 0 else 0.0)
    system.finish()
    wall = time.perf_counter() - start

    trajectory = folder / "trajectory.txt"
    keyframes = folder / "keyframes.txt"
    system.save_trajectory(trajectory)
    system.save_keyframe_trajectory(keyframes)
    config_path = folder / "config.yaml"
    dump_config(config, source.camera, config_path)
    groundtruth = _groundtruth(source, folder)

    stats = system.stats()
    summary = {
        "semnav_version": __version__,
        "source": str(source.root),
        "source_type": source.name,
        "frames": stats["frames"],
        "tracked": stats["tracked"],
        "lost": stats["lost"],
        "not_initialized": stats["not_initialized"],
        "skipped": stats["skipped"],
        "skipped_frames": skipped,
        "lost_reasons": lost_reasons,
        "keyframes": stats["keyframes"],
        "map_points": stats["map_points"],
        "keyframes_created": stats["keyframes_created"],
        "keyframes_culled": stats["keyframes_culled"],
        "points_created": stats["points_created"],
        "points_triangulated": stats["points_triangulated"],
        "points_culled": stats["points_culled"],
        "points_fused": stats["points_fused"],
        "ba_outliers": stats["ba_outliers"],
        "max_mapper_queue": stats["max_mapper_queue"],
        "wall_time_s": wall,
        "frames_per_second": done / wall if wall > 0 else 0.0,
        "realtime": realtime,
        "timings": summarize_timings(stats["timings_ms"]),
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
        "machine": {
            "processor": platform.processor() or platform.machine(),
            "python": platform.python_version(),
        },
        "outputs": {
            "trajectory": trajectory.name,
            "keyframes": keyframes.name,
            "config": config_path.name,
        },
    }
    report = folder / "report.json"
    write_json(report, summary)
    return RunOutputs(folder, trajectory, keyframes, config_path, report, groundtruth, summary)


def _groundtruth(source: Source, folder: Path) -> Path | None:
    if source.groundtruth_path is not None:
        return source.groundtruth_path
    writer = getattr(source, "write_groundtruth", None)
    return writer(folder / "groundtruth.txt") if writer else None
