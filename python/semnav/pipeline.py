"""Runs a source through the System and writes the run's output folder."""

from __future__ import annotations

import logging
import platform
import resource
import time
from collections.abc import Callable
from contextlib import closing
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from semnav._version import __version__
from semnav.config import SystemConfig, dump_config
from semnav.errors import ConfigError, SemnavError, describe
from semnav.guidance.session import GuidanceFrame, GuidanceSession, open_guidance
from semnav.navigation import (
    KeyframeClouds,
    SceneWorker,
    build_navigation,
    build_octree,
    floor_at_other_scale,
    map_depth_path,
    nav_palette,
    nearest_index,
    suggested_depth_scale,
)
from semnav.navigation import write_outputs as write_navigation
from semnav.outputs import LiveTrajectory, check_output_file, prepare_run_folder, write_json
from semnav.segmentation.keyframes import KeyframeSegmentation
from semnav.semantic_map import (
    Segmentation,
    labelled_objects,
    semantic_summary,
    write_semantic_ply,
)
from semnav.sources.frame import FrameError, Source
from semnav.stopping import StopRequest, ignoring_signals, stop_requests
from semnav.system import System
from semnav.viz import NullViewer, object_boxes

log = logging.getLogger("semnav")

ProgressCallback = Callable[[int, int, str, float], None]  # done, total, state, frames/s

# Under --realtime a recording's timestamp gap is waited out up to this long (a live camera
# would not pause for an hour); the rest of the replay keeps its pace after the gap.
MAX_REALTIME_WAIT_S = 1.0
CHECKPOINT_EVERY_S = 2.0  # report.json and keyframes.txt are rewritten this often


@dataclass
class RunOutputs:
    folder: Path
    trajectory: Path
    keyframes: Path
    config: Path
    report: Path
    groundtruth: Path | None
    summary: dict[str, Any]

    @property
    def interrupted(self) -> bool:
        return bool(self.summary.get("interrupted"))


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


DEPTH_SAMPLE_FRAMES = 30  # frames whose median depth is held against a loaded map's
DEPTH_UNITS_RATIO = 3.0


def diagnose(
    stats: dict[str, Any], reasons: dict[str, int], skipped: int, depth_note: str | None = None
) -> str | None:
    """Why a run tracked no frame, in a sentence a user can act on; None if it tracked.
    `depth_note`: this run's depth against a loaded map's (`depth_against_map`)."""
    if stats["tracked"] > 0:
        return None
    frames = stats["frames"]
    if frames == 0:
        return "the source delivered no frames"
    if skipped == frames:
        return f"all {frames} frames were unreadable (see skipped_frames in report.json)"
    if not reasons:
        return f"no frame of {frames} could be tracked"
    reason, count = max(reasons.items(), key=lambda kv: kv[1])
    hint = ""
    if depth_note:
        hint = f"; {depth_note}"
    elif "depth" in reason:
        hint = (
            "; check the camera's depth_scale (units per metre: 5000 for TUM, 1000 for "
            "millimetres) and depth.min_depth / max_depth"
        )
    elif "features" in reason:
        hint = "; the images may be blank, dark or out of focus, or orb settings too strict"
    return f"no frame tracked: {reason} in {count} of {frames} frames{hint}"


def depth_against_map(
    map_median_m: float | None, frame_medians_m: list[float], depth_scale: float
) -> str | None:
    """A sentence when this walk's depth is a factor of DEPTH_UNITS_RATIO or more from what the
    loaded map's walks measured, else None. Another view of the same place differs by less
    (facing a wall: half the map's median), a unit error by 5 or more."""
    if map_median_m is None or not frame_medians_m:
        return None
    here = float(np.median(frame_medians_m))
    ratio = here / map_median_m
    if 1 / DEPTH_UNITS_RATIO < ratio < DEPTH_UNITS_RATIO:
        return None
    how = f"{ratio:.2g} times farther" if ratio > 1 else f"{1 / ratio:.2g} times nearer"
    likely = suggested_depth_scale(depth_scale * ratio)
    fix = f"depth_scale {likely} would match the map" if likely else "check the depth_scale"
    return (
        f"these frames' depth is a median {here:.2f} m, the loaded map's {map_median_m:.2f} m "
        f"({how}), so its units may be wrong (or the map is of another place): {fix} (this "
        f"run's {depth_scale:g} units per metre)"
    )


def run_sequence(
    source: Source,
    out: str | Path,
    config: SystemConfig | None = None,
    max_frames: int | None = None,
    progress: ProgressCallback | None = None,
    realtime: bool = False,
    overwrite: bool = False,
    evaluate: bool = True,
    segmentation: Segmentation | None = None,
    segmentation_off: str | None = None,
    viewer: NullViewer | None = None,
    map_in: Path | None = None,
    map_out: Path | None = None,
) -> RunOutputs:
    """Tracks every frame of `source` and writes to `out`: trajectory.txt (streamed while
    tracking, then the mapped poses), keyframes.txt, config.yaml, report.json, and with
    ground truth groundtruth.txt / top_view.png and the ATE. With `realtime`, frames are fed
    no faster than their timestamps (a recording replayed as if live).

    Before any frame is tracked: `out` is checked (an earlier run is refused unless
    `overwrite`; it must be writable), the config is checked against the camera, and the
    ground truth is read. SIGINT / SIGTERM stop the run, which then writes everything it
    has with `"interrupted": true`.

    With `segmentation`, each new keyframe's image is segmented on a worker thread and fused
    into its map points' labels; semantic_points.ply holds the labelled map. Without it (or
    when it cannot run: `segmentation_off` says why) the run is geometry only and the
    report says so.

    With `map_in`, a map saved by an earlier run is loaded first and tracking relocalises
    against it (`config.localization_only`: without changing it). With `map_out`, the
    atlas is saved there at the end, interrupted runs included, atomically."""
    config = config or SystemConfig()
    if config.localization_only and map_in is None:
        raise ConfigError("localisation-only tracking needs a saved map (--map-in FILE)")
    if map_out is not None and Path(map_out).parent.resolve() != Path(out).resolve():
        check_output_file(map_out)  # one inside OUT is checked once OUT exists
    config.to_core(source.camera)  # validates config x camera, naming both files
    # Ground truth read and checked before an earlier run's files are removed.
    poses = _read_groundtruth(source) if evaluate else None
    folder = prepare_run_folder(Path(out), overwrite, source.root)
    if map_out is not None:
        check_output_file(map_out)
    groundtruth = _groundtruth_file(source, folder, poses) if evaluate else None
    live_source = bool(getattr(source, "live", False))  # a camera: frames come at their pace
    realtime = realtime or live_source
    if realtime and config.mapping.wait_for_mapper_max_s > 0:
        # A camera keeps only its newest frame: frames far apart mean semnav is slow, and
        # waiting for the mapper would delay the guidance's safety warnings further. A replay
        # at the recorded pace (--realtime) stands for a camera, and gives the mapper the
        # frames' own time.
        config = config.model_copy(deep=True)
        config.mapping.wait_for_mapper_max_s = 0.0
    system = System(source.camera, config)
    loaded = system.load_map(map_in) if map_in is not None else None
    # every map of the atlas (right after a load the main map is map 0, not necessarily the
    # one tracking will start in)
    loaded_keyframes = _atlas_keyframes(system) if map_in is not None else None
    known = len(source)  # 0: a live camera's frame count is unknown
    total = (max_frames or 0) if not known else min(max_frames or known, known)
    paths = {name: folder / name for name in ("trajectory.txt", "keyframes.txt", "config.yaml")}
    dump_config(config, source.camera, paths["config.yaml"])
    live = LiveTrajectory(paths["trajectory.txt"])
    run = _RunState(source, folder, realtime)
    if loaded is not None:
        run.points_loaded = system.stats()["points_created"]
    clouds = KeyframeClouds(source.camera) if config.semantics.navigation else None
    if clouds is not None and loaded is not None and map_in is not None:
        loaded["depth"] = _load_map_depth(clouds, Path(map_in), loaded, loaded_keyframes)
    viewer = viewer or NullViewer()
    labeller = None
    if segmentation is not None:

        def deliver(keyframe_id: int, labels: np.ndarray, confidence: np.ndarray) -> bool:
            viewer.keyframe_labels(run.keyframe_stamps.get(keyframe_id, 0.0), labels)
            return system.add_labels(keyframe_id, labels, confidence)

        believed = segmentation.believed()
        if config.semantics.exclude_dynamic:
            system.set_dynamic_classes(
                [
                    i
                    for i, name in enumerate(segmentation.classes.classes)
                    if name in segmentation.classes.dynamic and believed[i]
                ]
            )
        labeller = KeyframeSegmentation(
            segmentation.segmenter,
            deliver,
            believed,
            queue_size=config.semantics.queue,
        )
    elif segmentation_off:
        log.warning("%s", segmentation_off)
    scene = None
    # Deterministic runs build the navigation map at the end only: a live map on its own
    # thread would make object ids and first-seen times depend on thread timing.
    if (
        clouds is not None
        and config.semantics.navigation_rebuild_s > 0
        and not config.deterministic
    ):
        scene = SceneWorker(
            clouds,
            _cloud_poses(system, clouds),
            config.semantics.navigation_rebuild_s,
            folder=folder,
            extra_objects=_learned_objects(system, segmentation),
        )
        if len(clouds):  # a loaded map's clouds: its objects are known from the first frame
            scene.keyframe_added()
    guidance = None
    if config.guidance.enabled:
        guidance = open_guidance(
            config.guidance, source.camera, folder, live=realtime, threaded=not config.deterministic
        )
        if scene is not None:
            live_scene = scene
            guidance.known_objects = lambda: (live_scene.latest() or {}).get("objects", [])
    try:
        with stop_requests(source) as stop:
            _track_all(
                system,
                source,
                max_frames,
                total,
                progress,
                realtime,
                live,
                run,
                labeller,
                clouds,
                config.depth.max_depth,
                viewer,
                scene,
                guidance,
                stop,
                map_in is not None,
                None if config.localization_only or map_in is None else loaded_keyframes[1],
            )
            run.interrupted_by = stop.signal_name
            # The rest is written even if a second signal arrives meanwhile.
            with ignoring_signals():
                live.close()
                guided = (
                    guidance.close()
                    if guidance is not None
                    else {"enabled": False, "reason": "guidance.enabled is off"}
                )
                if scene is not None:
                    scene.close()
                if labeller is not None:
                    labeller.close(wait=run.interrupted_by is None)
                system.finish()
                if clouds is not None and map_in is not None:
                    run.depth_note = depth_against_map(
                        clouds.loaded_median_depth(),
                        run.depth_medians,
                        source.camera.depth_scale,
                    )
                    if run.depth_note and system.stats()["tracked"] > 0:
                        log.warning("map %s: %s", map_in, run.depth_note)
                saved = system.save_map(map_out) if map_out is not None else None
                if saved is not None and clouds is not None:
                    saved["depth"] = _save_map_depth(clouds, Path(map_out), saved, system)
                wall = time.perf_counter() - run.start
                system.save_trajectory(paths["trajectory.txt"])
                _save_other_maps(system, folder)
                system.save_keyframe_trajectory(paths["keyframes.txt"])
                summary = run.summary(system, wall, final=True)
                summary["semantics"] = _semantics(
                    system, folder, segmentation, segmentation_off, labeller
                )
                summary["navigation"], navigation = _navigation(
                    system, folder, clouds, scene, _learned_objects(system, segmentation)
                )
                summary["guidance"] = guided
                summary["map"] = {"loaded": loaded, "saved": saved}
                _final_view(viewer, system, segmentation, navigation)
                report = folder / "report.json"
                if groundtruth is not None:
                    summary.update(_evaluate(groundtruth, paths["trajectory.txt"], folder, summary))
                write_json(report, summary)
    finally:
        live.close()
        if guidance is not None:
            guidance.close()  # on an error too: the transcript closed, guidance.wav written
    return RunOutputs(
        folder,
        paths["trajectory.txt"],
        paths["keyframes.txt"],
        paths["config.yaml"],
        folder / "report.json",
        groundtruth,
        summary,
    )


def _atlas(system: System, stats: dict[str, Any]) -> dict[str, Any]:
    """The maps of the run and what happened to them (report.json's "atlas")."""
    maps = system.maps()
    events = system.events()
    return {
        "vocabulary": stats["vocabulary"],
        "vocabulary_load_ms": round(stats["vocabulary_load_ms"], 1),
        "main_map": maps[0]["id"] if maps else 0,
        "maps": [
            {**m, "trajectory": "trajectory.txt" if k == 0 else f"trajectory_map{m['id']}.txt"}
            for k, m in enumerate(maps)
        ],
        "maps_created": stats["maps_created"],
        "maps_merged": stats["maps_merged"],
        "loops_closed": stats["loops_closed"],
        "relocalisations": stats["relocalisations"],
        "times_lost": stats["times_lost"],
        # Frames posed by depth alone where features failed (dark, blank, blurred colour).
        "tracked_by_depth": stats["tracked_by_depth"],
        "tracked_by_depth_on_keyframes": stats["tracked_by_depth_on_keyframes"],
        # Poses found by appearance that the depth refuted: places that only look alike.
        "places_refused_by_depth": stats["places_refused_by_depth"],
        # Loop candidates further off than drift could make: look-alikes further along.
        "loops_refused_beyond_drift": stats["loops_refused_beyond_drift"],
        "events": events[:500],
        "events_left_out": max(0, len(events) - 500),
    }


def _save_other_maps(system: System, folder: Path) -> None:
    """trajectory_map<N>.txt for each map never merged into the main one (trajectory.txt)."""
    for stale in folder.glob("trajectory_map*.txt"):
        stale.unlink()
    for m in system.maps()[1:]:
        if m["frames"]:
            system.save_trajectory(folder / f"trajectory_map{m['id']}.txt", m["id"])


class _RunState:
    """Counts and reasons gathered while tracking, and the report built from them."""

    def __init__(self, source: Source, folder: Path, realtime: bool) -> None:
        self.source = source
        self.folder = folder
        self.realtime = realtime
        self.skipped: list[dict[str, Any]] = []
        self.reasons: dict[str, int] = {}
        self.done = 0
        self.gaps: list[dict[str, float]] = []
        self.interrupted_by: str | None = None
        self.keyframe_stamps: dict[int, float] = {}
        self.depth_medians: list[float] = []  # of the first frames with depth (metres)
        self.depth_note: str | None = None  # their depth against a loaded map's
        self.points_loaded = 0  # point ids a loaded map used up: not created by this run
        self.start = time.perf_counter()
        self.last_checkpoint = self.start

    def summary(self, system: System, wall: float, final: bool) -> dict[str, Any]:
        stats = system.stats()
        stream = getattr(self.source, "stats", None)
        summary = {
            "semnav_version": __version__,
            "status": (
                "interrupted" if self.interrupted_by else "complete" if final else "running"
            ),
            "interrupted": self.interrupted_by is not None,
            "interrupted_by": self.interrupted_by,
            "source": str(self.source.root),
            "source_type": self.source.name,
            "source_stream": stream.to_dict() if stream is not None else None,
            "frames": stats["frames"],
            "tracked": stats["tracked"],
            "lost": stats["lost"],
            "not_initialized": stats["not_initialized"],
            "skipped": stats["skipped"],
            "skipped_frames": self.skipped,
            "lost_reasons": self.reasons,
            "diagnosis": diagnose(stats, self.reasons, len(self.skipped), self.depth_note),
            "keyframes": stats["keyframes"],
            "map_points": stats["map_points"],
            "keyframes_created": stats["keyframes_created"],
            "keyframes_culled": stats["keyframes_culled"],
            "points_created": stats["points_created"] - self.points_loaded,  # this run's
            "points_triangulated": stats["points_triangulated"],
            "points_culled": stats["points_culled"],
            "points_fused": stats["points_fused"],
            "ba_outliers": stats["ba_outliers"],
            # Local BAs cut short for a newer keyframe, and keyframes whose BA never started.
            "ba_interrupted": stats["ba_interrupted"],
            "ba_skipped": stats["ba_skipped"],
            "max_mapper_queue": stats["max_mapper_queue"],
            "mapper_wait_timeouts": stats["mapper_wait_timeouts"],
            # Poses optimised again after the final bundle adjustment (mapping.refine_frames)
            # and the matches kept for it during the run.
            "frames_refined": stats["frames_refined"],
            "refinement_matches": stats["refinement_matches"],
            "atlas": _atlas(system, stats),
            "wall_time_s": wall,
            "frames_per_second": self.done / wall if wall > 0 else 0.0,
            "realtime": self.realtime,
            "realtime_gaps": self.gaps,
            "timings": summarize_timings(stats["timings_ms"]),
            "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
            "machine": {
                "processor": platform.processor() or platform.machine(),
                "python": platform.python_version(),
            },
            "outputs": {
                "trajectory": "trajectory.txt",
                "keyframes": "keyframes.txt",
                "config": "config.yaml",
            },
        }
        return summary

    def checkpoint(self, system: System) -> None:
        """Rewrites report.json (status "running") and keyframes.txt atomically."""
        now = time.perf_counter()
        if now - self.last_checkpoint < CHECKPOINT_EVERY_S:
            return
        self.last_checkpoint = now
        system.save_keyframe_trajectory(self.folder / "keyframes.txt")
        write_json(self.folder / "report.json", self.summary(system, now - self.start, False))


def _track_all(
    system: System,
    source: Source,
    max_frames: int | None,
    total: int,
    progress: ProgressCallback | None,
    realtime: bool,
    live: LiveTrajectory,
    run: _RunState,
    labeller: KeyframeSegmentation | None,
    clouds: KeyframeClouds | None,
    max_depth: float,
    viewer: NullViewer,
    scene: SceneWorker | None = None,
    guidance: GuidanceSession | None = None,
    stop: StopRequest | None = None,
    frame_clouds: bool = False,
    mapped_area: np.ndarray | None = None,
) -> None:
    """Tracks frame after frame until the source ends or `stop` is requested (looked at
    between frames, so every worker is left in a consistent state). `frame_clouds` (a loaded
    map): frames' depth clouds stand in for the keyframes' that walking it does not make;
    `mapped_area` (its keyframes' poses, when mapping goes on): only there."""
    stop = stop or StopRequest()
    live_source = bool(getattr(source, "live", False))
    state = "not_initialized"
    clock_offset = 0.0  # seconds of recording skipped over by capped gaps
    first_stamp: float | None = None
    # closing(): a camera's capture stops when the run does, not when collected
    with closing(source.frames(max_frames=max_frames)) as frames:
        for item in frames:
            if stop.requested:
                break
            if realtime and not live_source:
                first_stamp = item.timestamp if first_stamp is None else first_stamp
                wait = (item.timestamp - first_stamp - clock_offset) - (
                    time.perf_counter() - run.start
                )
                if wait > MAX_REALTIME_WAIT_S:
                    log.warning(
                        "frame %d: %.1f s gap in the timestamps; replaying it as %.1f s",
                        item.index,
                        wait,
                        MAX_REALTIME_WAIT_S,
                    )
                    run.gaps.append({"index": item.index, "gap_s": wait})
                    clock_offset += wait - MAX_REALTIME_WAIT_S
                    wait = MAX_REALTIME_WAIT_S
                if wait > 0 and stop.sleep(wait):
                    break
            arrival = time.perf_counter()  # the frame is semnav's from here (guidance latency)
            if isinstance(item, FrameError):
                log.warning("skipping frame %d: %s", item.index, item.message)
                run.skipped.append(
                    {"index": item.index, "timestamp": item.timestamp, "error": item.message}
                )
                system.track(item)
                if guidance is not None:
                    guidance.submit(GuidanceFrame(item.index, item.timestamp, arrival, None, None))
            else:
                if (
                    frame_clouds
                    and item.depth is not None
                    and len(run.depth_medians) < DEPTH_SAMPLE_FRAMES
                ):
                    d = item.depth[::8, ::8]
                    # Not cut at max_depth as the map's clouds were: depth 5 times too far
                    # would be mostly cut, and its median with it.
                    d = d[(d > 0) & np.isfinite(d)]
                    if len(d):
                        run.depth_medians.append(float(np.median(d)))
                result = system.track(item)
                state = result.state
                if result.reason:
                    run.reasons[result.reason] = run.reasons.get(result.reason, 0) + 1
                if state == "ok":
                    live.append(item.timestamp, result.T_w_c)
                if guidance is not None:
                    pose = result.T_w_c if state == "ok" else None
                    guidance.submit(
                        GuidanceFrame(item.index, item.timestamp, arrival, pose, item.depth)
                    )
                viewer.frame(
                    item.index, item.timestamp, item.rgb, result.T_w_c if state == "ok" else None
                )
                if result.keyframe_id >= 0:
                    run.keyframe_stamps[result.keyframe_id] = item.timestamp
                    if labeller is not None:
                        labeller.submit(result.keyframe_id, item.rgb)
                    if clouds is not None:
                        clouds.add(item.timestamp, item.depth, max_depth)
                        if frame_clouds:
                            clouds.seen_from(result.T_w_c)
                    if scene is not None:
                        scene.keyframe_added()
                elif (
                    frame_clouds
                    and clouds is not None
                    and state == "ok"
                    and clouds.wants(result.T_w_c, mapped_area)
                    and (anchor := _frame_anchor(system, result)) is not None
                ):  # no keyframe here (the loaded map has them): what is around, from frames
                    clouds.add(
                        item.timestamp, item.depth, max_depth, T_w_c=result.T_w_c, anchor=anchor
                    )
                    if scene is not None:
                        scene.keyframe_added()
                if live_source:
                    source.behind(item.index)  # type: ignore[attr-defined]
            run.done += 1
            run.checkpoint(system)
            if progress:
                elapsed = time.perf_counter() - run.start
                progress(run.done, total, state, run.done / elapsed if elapsed > 0 else 0.0)


def _load_map_depth(
    clouds: KeyframeClouds,
    map_in: Path,
    loaded: dict[str, Any],
    keyframes: tuple[np.ndarray, np.ndarray],
) -> dict[str, Any]:
    """The depth clouds saved beside a loaded map (`keyframes`: its (stamps, T_w_c)), so the
    navigation map holds what the map's walks saw: report.json's map.loaded.depth. A missing
    or damaged file only costs that."""
    path = map_depth_path(map_in)
    if not path.is_file():
        return {"loaded": False, "reason": f"no {path.name} beside the map"}
    try:
        counts = clouds.load(
            path, _map_key(loaded), dict(zip(map(float, keyframes[0]), keyframes[1]))
        )
    except ValueError as error:
        log.warning("%s: the navigation map starts from this walk's depth", error)
        return {"loaded": False, "reason": str(error)}
    if "note" in counts:
        log.warning("%s: %s", path, counts["note"])
    return {"loaded": True, **counts}


def _save_map_depth(
    clouds: KeyframeClouds, map_out: Path, saved: dict[str, Any], system: System
) -> dict[str, Any]:
    """The depth clouds beside a saved map (report.json's map.saved.depth); the map itself is
    saved already, so a failure here only costs the next walk the map's objects."""
    try:
        _cloud_poses(system, clouds)()  # the frames' clouds where their keyframes are now
        return {"saved": True, **clouds.save(map_depth_path(map_out), _atlas_keyframes(system)[0],
                                             _map_key(saved))}  # fmt: skip
    except OSError as error:
        log.warning("%s: the map is saved without its depth clouds", error)
        return {"saved": False, "reason": str(error)}


def _map_key(info: dict[str, Any]) -> list[int]:
    """A saved map file's identity for the depth file beside it: keyframes, points, bytes."""
    return [int(info["keyframes"]), int(info["points"]), int(info["bytes"])]


def _atlas_keyframes(system: System) -> tuple[np.ndarray, np.ndarray]:
    """(stamps (N,), T_w_c (N, 4, 4)) of every keyframe of every map of the atlas."""
    both = [system.keyframe_trajectory(m["id"]) for m in system.maps()]
    if not both:
        return np.zeros(0), np.zeros((0, 4, 4))
    return np.concatenate([t for t, _ in both]), np.concatenate([T for _, T in both])


def _frame_anchor(system: System, result: Any) -> tuple[float, np.ndarray] | None:
    """(stamp, T_w_kf) of the keyframe nearest a tracked frame, for its cloud to move with; None
    when the frame is not in the main map (the navigation map's): a map begun when lost has
    keyframes, and their clouds, of its own."""
    main = system.main_map()
    if result.map_id != main:
        return None
    stamps, poses = system.keyframe_trajectory(main)
    if not len(stamps):
        return None
    k = nearest_index(poses[:, :3, 3], result.T_w_c[:3, 3])
    return float(stamps[k]), poses[k]


def _cloud_poses(system: System, clouds: KeyframeClouds) -> Any:
    """() -> (stamps, T_w_c) the depth clouds are placed with: the main map's keyframes' current
    poses, then those of the frames kept by a run on a loaded map, moved with their anchor
    keyframes (left out while those are in another map of the atlas)."""

    def poses() -> tuple[np.ndarray, np.ndarray]:
        maps = system.maps()  # the main map first
        main = maps[0]["id"] if maps else system.main_map()
        elsewhere = None
        if clouds.frame_poses and len(maps) > 1:
            elsewhere = {float(t) for m in maps[1:] for t in system.keyframe_trajectory(m["id"])[0]}
        return clouds.with_frames(*system.keyframe_trajectory(main), elsewhere)

    return poses


def _semantics(
    system: System,
    folder: Path,
    segmentation: Segmentation | None,
    off: str | None,
    labeller: KeyframeSegmentation | None,
) -> dict[str, Any]:
    """Writes semantic_points.ply and returns the report's semantics section."""
    if segmentation is None or labeller is None:
        return {"enabled": False, "reason": off or "no segmenter"}
    points = system.map_points()
    write_semantic_ply(folder / "semantic_points.ply", points, segmentation.classes)
    return {
        "enabled": True,
        "model": str(segmentation.model),
        "class_table": segmentation.classes.name,
        "scene": segmentation.scene,
        "believed_classes": [
            name for name, ok in zip(segmentation.classes.classes, segmentation.believed()) if ok
        ],
        **labeller.stats.to_dict(),
        **semantic_summary(points, segmentation.classes),
    }


def _learned_objects(system: System, segmentation: Segmentation | None) -> Any:
    """(floor normal, d) -> objects from the labelled map points, or None without labels."""
    if segmentation is None:
        return None

    def objects(normal: np.ndarray, d: float) -> list[dict[str, Any]]:
        return labelled_objects(
            system.map_points(),
            segmentation.classes,
            segmentation.scene,
            normal,
            d,
            map_id=system.main_map(),
        )

    return objects


def _navigation(
    system: System,
    folder: Path,
    clouds: KeyframeClouds | None,
    scene: SceneWorker | None = None,
    learned: Any = None,
) -> tuple[dict[str, Any], dict[str, Any] | None]:
    """Floor, navigation voxels and objects from the keyframes' depth at their final poses:
    (the report's section, the navigation map or None)."""
    if clouds is None:
        return {"enabled": False, "reason": "semantics.navigation is off"}, None
    start = time.perf_counter()
    stamps, poses = _cloud_poses(system, clouds)()
    scans = clouds.place(stamps, poses)
    points = np.concatenate([p for _, p in scans]) if scans else np.zeros((0, 3))
    # The floor's prior and the camera it is measured from: the earliest cloud's (the first
    # keyframe's, or on a loaded map the first kept frame's; a frame's pose wins a shared stamp).
    kept = {round(float(t), 6) for t in clouds.clouds}
    by_stamp = {round(float(t), 6): T for t, T in zip(stamps, poses) if round(float(t), 6) in kept}
    first = by_stamp[min(by_stamp)] if by_stamp else np.eye(4)
    frames = {round(float(t), 6) for t in clouds.frame_poses}
    seen_from = "first frame kept" if by_stamp and min(by_stamp) in frames else "first keyframe"
    navigation = build_navigation(points, first, scans)
    if navigation is None:
        reason = f"no floor found in {len(points)} depth points"
        units = (
            floor_at_other_scale(points, first, clouds.camera.depth_scale)
            if len(points) >= 100
            else None
        )
        if units:
            log.warning("navigation: %s", units)
        return {"enabled": False, "reason": f"{reason}; {units}" if units else reason}, None
    if learned is not None:
        floor = navigation["floor"]
        navigation["objects"] += learned(np.asarray(floor["normal"]), floor["d"])
    if scene is not None:  # the same objects keep the ids they had during the run
        stamp = float(max(stamps)) if len(stamps) else 0.0
        navigation["objects"] = scene.track(navigation["objects"], stamp)
    navigation["keyframes"] = len(clouds) - len(clouds.frame_poses)  # for objects.json
    navigation["frames"] = len(clouds.frame_poses)
    classified = time.perf_counter()
    octree = build_octree(scans, navigation["map"])
    tree = octree.stats()
    _, frame_poses = system.trajectory()
    outputs = write_navigation(folder, navigation, frame_poses[:, :3, 3], octree)
    return {
        "enabled": True,
        "floor": {**navigation["floor"], "camera": f"the {seen_from}"},  # camera_height's
        "voxels_by_class": navigation["voxels_by_class"],
        "objects": [
            {
                "class": o["kind"],
                "source": o.get("source", "geometry"),
                "centroid": o["centroid"],
                "top_height": o["top"],
            }
            for o in navigation["objects"]
        ],
        "keyframes": navigation["keyframes"],
        "frames": navigation["frames"],  # frame clouds of a run on a loaded map
        "live": _live_section(scene),
        "points": int(len(points)),
        "classify_s": classified - start,
        "octree": {
            "voxel_m": 0.05,
            "occupied_voxels": tree["occupied_leaves"],
            "labelled_voxels": tree["labelled_voxels"],
            "memory_mb": tree["memory_bytes"] / 1e6,
            # keyframes' clouds, and frames' on a loaded map
            "insert_ms_per_cloud": summarize_timings({"insert": tree["insert_ms"]})["insert"]
            if tree["insert_ms"]
            else None,
        },
        "time_s": time.perf_counter() - start,
        "outputs": outputs,
    }, navigation


def _live_section(scene: SceneWorker | None) -> dict[str, Any]:
    """What the live navigation map did during the run (report.json's navigation.live)."""
    if scene is None:
        return {"enabled": False}
    return {
        "enabled": True,
        "updates": len(scene.rebuilds),
        "update_ms": summarize_timings({"u": [t * 1e3 for t in scene.rebuilds]})["u"]
        if scene.rebuilds
        else None,
        **scene.counts,
    }


def _final_view(
    viewer: NullViewer,
    system: System,
    segmentation: Segmentation | None,
    navigation: dict[str, Any] | None,
) -> None:
    """The whole map for the viewer: trajectory, labelled points, voxels, object boxes."""
    if type(viewer) is NullViewer:
        return
    _, poses = system.trajectory()
    points = system.map_points()
    table = segmentation.classes if segmentation is not None else None
    if table is not None:
        colours = table.palette()[points["label"]]
    else:
        colours = np.full((len(points["label"]), 3), 160, np.uint8)
    outputs: dict[str, Any] = {
        "trajectory": poses[:, :3, 3],
        "points": {"xyz": points["xyz"], "colours": colours},
    }
    if navigation is not None:
        palette = nav_palette(navigation["class_names"])
        voxels = navigation["voxels"]
        outputs["voxels"] = {"xyz": voxels["xyz"], "colours": palette[voxels["cls"]]}
        outputs["objects"] = object_boxes(navigation["objects"], navigation["floor"]["normal"])
    viewer.final(**outputs)


def _evaluate(
    groundtruth: Path, trajectory: Path, folder: Path, summary: dict[str, Any]
) -> dict[str, Any]:
    """ATE and the top view; a failure is reported in the report, never lost with it."""
    if summary["tracked"] < 3:
        return {"evaluation_error": f"only {summary['tracked']} tracked frames; ATE needs 3"}
    from semnav.eval import evaluate_trajectory, plot_top_view

    try:
        metrics = evaluate_trajectory(groundtruth, trajectory)
        plot = plot_top_view(groundtruth, trajectory, folder / "top_view.png")
    except (SemnavError, ValueError, OSError) as error:
        log.warning("evaluation failed: %s", describe(error))
        return {"evaluation_error": describe(error)}
    return {"evaluation": metrics.to_dict(), "top_view": plot.name}


def _read_groundtruth(source: Source) -> list[tuple[float, np.ndarray]] | None:
    """Reads and checks the ground truth (a bad one stops the run before it starts); returns
    a 7-Scenes folder's poses, which have no TUM file yet."""
    from semnav.eval.trajectory import read_trajectory

    if source.groundtruth_path is not None:
        read_trajectory(source.groundtruth_path)
        return None
    return source.groundtruth() if hasattr(source, "groundtruth") else None


def _groundtruth_file(
    source: Source, folder: Path, poses: list[tuple[float, np.ndarray]] | None
) -> Path | None:
    """The ground truth as a TUM file: the folder's own, or the 7-Scenes poses written to
    OUT/groundtruth.txt."""
    if source.groundtruth_path is not None:
        return source.groundtruth_path
    if poses and hasattr(source, "write_groundtruth"):
        return source.write_groundtruth(folder / "groundtruth.txt", poses)
    return None
