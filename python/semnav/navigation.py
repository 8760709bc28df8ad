"""Navigation classes and objects from the keyframes' depth (no training data): the floor,
walls, obstacles, head-height overhangs, drop-offs, table- and seat-height surfaces.

The run keeps a sparse depth cloud of each keyframe (every 4th pixel, camera frame); at the
end they are placed with the final (bundle-adjusted) keyframe poses, the floor is fitted with
the first keyframe's up axis as the only prior, and the C++ NavigationMap classifies voxels and
finds objects. Outputs: objects.json, navigation_voxels.ply and semantic_top_view.png.
"""

from __future__ import annotations

import io
import json
import logging
import threading
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from semnav.config import CameraConfig
from semnav.outputs import write_bytes_atomically, write_json, write_ply
from semnav.stopping import join_or_leave
from semnav.wearer import WearerFrame

log = logging.getLogger("semnav")

NAV_COLOURS = {  # RGB per navigation class, for the PLY and the top view
    "unknown": (90, 90, 90),
    "floor": (120, 190, 120),
    "wall": (150, 150, 170),
    "obstacle": (230, 140, 40),
    "overhang": (220, 40, 40),
    "drop-off": (60, 60, 220),
    "step up": (230, 210, 60),
    "above": (200, 200, 200),
}
CLOUD_STEP = 4  # pixels between depth samples kept per keyframe
# Runs on a loaded map keep frames' clouds where no keyframes are made: one per
# 0.1 m or 10 degrees of new viewpoint (on the sample: 10 clouds where mapping made 19
# keyframes, the same floor and objects), at most 300 (~11 MB at VGA), oldest dropped first.
FRAME_SPACING_M = 0.1
FRAME_SPACING_DEG = 10.0
MAX_FRAME_CLOUDS = 300
# Mapping on in a loaded map: frames keep clouds only this near a loaded keyframe (its area).
MAPPED_AREA_M = 0.5
MAPPED_AREA_DEG = 45.0
CLOUD_FILE_VERSION = 1  # MAP.depth.npz, the clouds beside a saved map
FLOOR_PART_SCANS = 5  # clouds per part when the floor is not found in the whole (fit_floor)


def nav_palette(names: list[str]) -> np.ndarray:
    """(len(names), 3) uint8 RGB: row i is navigation class i's colour."""
    return np.array([NAV_COLOURS.get(n, NAV_COLOURS["unknown"]) for n in names], np.uint8)


@dataclass
class KeyframeClouds:
    """Sparse depth of each keyframe (every `step`th pixel, millimetres as uint16: 38 kB a
    VGA keyframe, a sixth of its points as floats), placed with the keyframes' current poses.

    Walking a loaded map makes no keyframes where the map has them already (and
    localisation-only tracking none at all), so there a frame's cloud is kept with the pose it
    was tracked at (`add(..., T_w_c=)`; a localisation-only map does not change, so neither does
    the pose; a map still being mapped moves its keyframes by millimetres) whenever no kept
    frame or keyframe is within `FRAME_SPACING_M` and `FRAME_SPACING_DEG` of it; the oldest go
    first beyond `max_frames`, so a long walk keeps what is around the wearer.

    A frame's cloud is anchored to a keyframe of the map it was tracked in (`add(...,
    anchor=)`, or the nearest keyframe when first placed): loop closing and map merging move
    keyframes, and the cloud moves with its anchor (`follow`), as keyframes' own clouds do. A
    culled anchor hands the cloud to the nearest keyframe left; one in a map that is no
    longer the main map leaves the cloud out until it is again."""

    camera: CameraConfig
    step: int = CLOUD_STEP
    clouds: dict[float, np.ndarray] = field(default_factory=dict)  # timestamp -> mm
    frame_poses: dict[float, np.ndarray] = field(default_factory=dict)  # timestamp -> T_w_c
    max_frames: int = MAX_FRAME_CLOUDS
    # frame stamp -> (its anchor keyframe's stamp, T_kf_c): what `follow` moves it with
    _anchors: dict[float, tuple[float, np.ndarray]] = field(default_factory=dict, repr=False)
    _away: set[float] = field(default_factory=set, repr=False)  # anchored outside the main map
    _keyframe_views: list[np.ndarray] = field(default_factory=list, repr=False)
    # stamp -> pose of the clouds loaded with a map: this walk's clouds of the same view
    # replace them, so what changed since the map's walks shows
    _loaded: dict[float, np.ndarray] = field(default_factory=dict, repr=False)
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False)
    _rays: np.ndarray | None = field(default=None, repr=False)

    def snapshot(self) -> KeyframeClouds:
        """A copy that another thread may place while this one goes on adding."""
        with self._lock:
            return KeyframeClouds(
                self.camera,
                self.step,
                dict(self.clouds),
                dict(self.frame_poses),
                self.max_frames,
                _anchors=dict(self._anchors),
                _away=set(self._away),
                _rays=self._rays,
            )

    def add(
        self,
        timestamp: float,
        depth: np.ndarray,
        max_depth: float,
        T_w_c: np.ndarray | None = None,
        anchor: tuple[float, np.ndarray] | None = None,
    ) -> None:
        """A keyframe's cloud, or with `T_w_c` a frame's at its tracked pose; `anchor`: (stamp,
        T_w_kf) of a keyframe of the same map, now, which the cloud then moves with."""
        d = depth[:: self.step, :: self.step]
        ok = (d > 0) & (d < min(max_depth, 65.0)) & np.isfinite(d)
        mm = np.rint(np.where(ok, d, 0) * 1000.0).astype(np.uint16)
        with self._lock:
            self.clouds[float(timestamp)] = mm
            # a replay's frame at a loaded keyframe's stamp: that very view, replaced here
            replaced = self._loaded.pop(float(timestamp), None) is not None
            if T_w_c is None:
                return
            self.frame_poses[float(timestamp)] = np.array(T_w_c, np.float64)
            if anchor is not None:
                self._anchor(float(timestamp), round(float(anchor[0]), 6), anchor[1])
            if not replaced:
                self._replace_loaded(float(timestamp), T_w_c)
            while len(self.frame_poses) > self.max_frames:  # the first kept (loaded ones first)
                oldest = next(iter(self.frame_poses))
                self._forget(oldest)

    def seen_from(self, T_w_c: np.ndarray) -> None:
        """Notes where this walk's keyframe's cloud was taken (its pose as tracked), so that
        `covers` keeps no frame's cloud of the same view beside it (and a loaded one goes)."""
        with self._lock:
            self._keyframe_views.append(np.array(T_w_c, np.float64))
            self._replace_loaded(None, T_w_c)

    def _replace_loaded(self, stamp: float | None, T_w_c: np.ndarray) -> None:
        """Drops the loaded cloud nearest the view just taken, if (nearly) the same view: one
        for one, so that the map's other views stay (under the lock)."""
        stamps = [t for t in self._loaded if t != stamp]
        if not stamps:
            return
        poses = np.stack([self._loaded[t] for t in stamps])
        near = _near(poses, T_w_c, FRAME_SPACING_M, FRAME_SPACING_DEG)
        if near.any():
            distance = np.linalg.norm(poses[:, :3, 3] - T_w_c[:3, 3], axis=1)
            t = stamps[int(np.argmin(np.where(near, distance, np.inf)))]
            self._forget(t)

    def _forget(self, t: float) -> None:
        """Drops a kept cloud and all that is known of it (under the lock)."""
        del self.clouds[t]
        for held in (self.frame_poses, self._loaded, self._anchors):
            held.pop(t, None)
        self._away.discard(t)

    def _anchor(self, t: float, keyframe: float, T_w_kf: np.ndarray) -> None:
        self._anchors[t] = (keyframe, np.linalg.inv(T_w_kf) @ self.frame_poses[t])

    def follow(
        self, stamps: np.ndarray, poses: np.ndarray, elsewhere: set[float] | None = None
    ) -> None:
        """Moves each frame's cloud with its anchor keyframe (the main map's `stamps`, `poses`
        now): after a loop correction or a merge the frame clouds lie where the keyframes
        around them went. An anchor no longer there (culled) passes the cloud, where it last
        lay, to the nearest keyframe; one in `elsewhere` (stamps of keyframes of the atlas's
        other maps) leaves the cloud out of this map."""
        by_stamp = {round(float(t), 6): T for t, T in zip(stamps, poses)}
        if not by_stamp:
            return
        keys = list(by_stamp)
        centres = np.stack([by_stamp[k][:3, 3] for k in keys])
        away = {round(float(t), 6) for t in (elsewhere or ())}
        with self._lock:
            lost = []
            for t, T_w_c in self.frame_poses.items():
                anchor = self._anchors.get(t)
                if anchor is not None and anchor[0] in by_stamp:
                    self.frame_poses[t] = by_stamp[anchor[0]] @ anchor[1]
                    self._away.discard(t)
                elif anchor is not None and anchor[0] in away:
                    self._away.add(t)
                elif t in self._away:  # its pose is another map's, and that anchor is gone
                    lost.append(t)
                else:  # never anchored (an older depth file) or its keyframe was culled
                    nearest = keys[nearest_index(centres, T_w_c[:3, 3])]
                    self._anchor(t, nearest, by_stamp[nearest])
            for t in lost:
                self._forget(t)

    def covers(self, T_w_c: np.ndarray) -> bool:
        """Whether this walk kept a frame's or a keyframe's cloud from (nearly) this pose (a
        cloud loaded with the map does not count: this walk's replaces it)."""
        with self._lock:
            fresh = [
                T
                for t, T in self.frame_poses.items()
                if t not in self._loaded and t not in self._away
            ]
            if not fresh and not self._keyframe_views:
                return False
            kept = np.stack(fresh + self._keyframe_views)
        return _any_near(kept, T_w_c, FRAME_SPACING_M, FRAME_SPACING_DEG)

    def wants(self, T_w_c: np.ndarray, mapped: np.ndarray | None = None) -> bool:
        """Whether a frame tracked at T_w_c should keep its cloud: not `covers`, and with
        `mapped` (the loaded keyframes' poses, when mapping goes on in a loaded map) within
        MAPPED_AREA_M and MAPPED_AREA_DEG of one, where no new keyframes will come; elsewhere
        the new keyframes bring their clouds, and their poses follow bundle adjustment."""
        if mapped is not None and not _any_near(mapped, T_w_c, MAPPED_AREA_M, MAPPED_AREA_DEG):
            return False
        return not self.covers(T_w_c)

    def save(self, path: Path, keyframe_stamps: np.ndarray, map_key: list[int]) -> dict[str, int]:
        """Writes the clouds of the keyframes still in the map (`keyframe_stamps`) and the kept
        frames' (with their poses) beside a saved map, atomically, so that a walk on the loaded
        map knows everything the map's walks saw, not only what it sees itself. `map_key`
        (the map file's keyframes, points, bytes) ties the file to that save of the map."""
        wanted = {round(float(t), 6) for t in keyframe_stamps}
        with self._lock:
            frames = sorted(t for t in self.frame_poses if t not in self._away)
            keyframes = [
                t
                for t in sorted(self.clouds)
                if round(t, 6) in wanted and t not in self.frame_poses
            ]
            empty = np.zeros((0, 0, 0), np.uint16)
            arrays = {
                "version": np.array([CLOUD_FILE_VERSION]),
                "map": np.array(map_key, np.int64),
                "camera": np.array(_camera_key(self.camera, self.step)),
                "keyframe_stamps": np.array(keyframes, np.float64),
                "keyframe_mm": np.stack([self.clouds[t] for t in keyframes])
                if keyframes
                else empty,
                "frame_stamps": np.array(frames, np.float64),
                "frame_poses": np.array([self.frame_poses[t] for t in frames]).reshape(-1, 4, 4),
                "frame_mm": np.stack([self.clouds[t] for t in frames]) if frames else empty,
                # each frame's anchor keyframe (NaN: none), so that a walk on the loaded map
                # moves it with the keyframe of the right map
                "frame_anchors": np.array(
                    [self._anchors[t][0] if t in self._anchors else np.nan for t in frames],
                    np.float64,
                ),
            }
        buffer = io.BytesIO()
        np.savez_compressed(buffer, **arrays)
        write_bytes_atomically(path, buffer.getvalue())
        return {"keyframes": len(keyframes), "frames": len(frames), "bytes": len(buffer.getvalue())}

    def load(
        self, path: Path, map_key: list[int], keyframes: dict[float, np.ndarray]
    ) -> dict[str, Any]:
        """Adds the clouds saved beside a map (`save`): those of the loaded map's `keyframes`
        (stamp -> pose; placed by stamp, so a file from another save of the map still serves
        them), and, if the file was written with this save (`map_key`), the kept frames' at
        their poses (the newest `max_frames`). Raises ValueError naming what is wrong with the
        file (a walk then goes on with its own frames' clouds only)."""
        try:
            with np.load(path, allow_pickle=False) as data:
                arrays = {k: data[k] for k in data.files}
        except Exception as error:  # noqa: BLE001 - any damage: zip, zlib, npy headers
            raise ValueError(f"{path}: not a readable depth file ({error})") from None
        need = ("version", "map", "camera", "keyframe_stamps", "keyframe_mm", "frame_stamps",
                "frame_poses", "frame_mm")  # fmt: skip
        numeric = {"version": "iu", "map": "iu", "camera": "fiu", "keyframe_stamps": "f", "frame_stamps": "f",
                   "frame_poses": "f", "frame_anchors": "f"}  # fmt: skip
        if any(k in arrays and arrays[k].dtype.kind not in kinds for k, kinds in numeric.items()):
            raise ValueError(f"{path}: not a semnav depth file (arrays of the wrong type)")
        if (
            any(k not in arrays for k in need)
            or arrays["version"].shape != (1,)
            or int(arrays["version"][0]) != CLOUD_FILE_VERSION
        ):
            raise ValueError(f"{path}: not a semnav depth file of version {CLOUD_FILE_VERSION}")
        same_save = arrays["map"].shape == (len(map_key),) and arrays["map"].tolist() == list(
            map_key
        )
        key = _camera_key(self.camera, self.step)
        if arrays["camera"].shape != (len(key),) or not np.allclose(arrays["camera"], key):
            raise ValueError(f"{path}: made with another camera or sampling step")
        if any(
            arrays[k].ndim != 1 or not np.all(np.isfinite(arrays[k]))
            for k in ("keyframe_stamps", "frame_stamps")
        ):
            raise ValueError(f"{path}: timestamps damaged")
        kf_t, kf_mm = arrays["keyframe_stamps"], arrays["keyframe_mm"]
        fr_t, fr_T, fr_mm = arrays["frame_stamps"], arrays["frame_poses"], arrays["frame_mm"]
        shape = (-(-self.camera.height // self.step), -(-self.camera.width // self.step))
        for mm, stamps in ((kf_mm, kf_t), (fr_mm, fr_t)):
            if len(stamps) and (mm.dtype != np.uint16 or mm.shape != (len(stamps), *shape)):
                raise ValueError(f"{path}: clouds of the wrong shape or type")
        if fr_T.shape != (len(fr_t), 4, 4) or not np.all(np.isfinite(fr_T)):
            raise ValueError(f"{path}: frame poses damaged")
        fr_a = arrays.get("frame_anchors", np.full(len(fr_t), np.nan))  # none before
        if fr_a.shape != (len(fr_t),):
            raise ValueError(f"{path}: frame anchors damaged")
        by_stamp = {round(float(t), 6): T for t, T in keyframes.items()}
        kept = [(float(t), mm) for t, mm in zip(kf_t, kf_mm) if round(float(t), 6) in by_stamp]
        frames = list(zip(fr_t, fr_T, fr_mm, fr_a))[-self.max_frames :] if same_save else []
        with self._lock:
            for t, mm in kept:
                self.clouds[t] = mm
                self._loaded[t] = by_stamp[round(t, 6)]
            for t, T, mm, a in frames:
                self.clouds[float(t)] = mm
                self.frame_poses[float(t)] = T
                self._loaded[float(t)] = T
                anchor = round(float(a), 6) if np.isfinite(a) else None
                if anchor in by_stamp:  # the map's keyframe, as loaded: where it was saved
                    self._anchor(float(t), anchor, by_stamp[anchor])
        counts: dict[str, Any] = {"keyframes": len(kept), "frames": len(frames)}
        if not same_save:
            counts["note"] = (
                f"written with another save of the map: {len(kept)} of its {len(kf_t)} "
                f"keyframes' clouds used, its {len(fr_t)} frames' not"
            )
        return counts

    def with_frames(
        self, stamps: np.ndarray, poses: np.ndarray, elsewhere: set[float] | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """The keyframes' (stamps, T_w_c) and then the kept frames' (moved with their anchors,
        `follow`): what `place` and the live map place the clouds with."""
        self.follow(stamps, poses, elsewhere)
        with self._lock:
            frames = sorted((t, T) for t, T in self.frame_poses.items() if t not in self._away)
        if not frames:
            return stamps, poses
        return (
            np.concatenate([np.asarray(stamps, np.float64), [t for t, _ in frames]]),
            np.concatenate([np.asarray(poses).reshape(-1, 4, 4), [T for _, T in frames]]),
        )

    def loaded_median_depth(self) -> float | None:
        """The median depth (m) of the clouds loaded with a map (None without any): what the
        map's walks measured, to hold this walk's depth against."""
        with self._lock:
            mm = [self.clouds[t] for t in self._loaded if t in self.clouds]
        values = np.concatenate([m[m > 0] for m in mm]) if mm else np.zeros(0)
        return float(np.median(values)) / 1000.0 if len(values) else None

    def __len__(self) -> int:
        return len(self.clouds)

    def points_c(self, stamp: float) -> np.ndarray:
        """(N, 3) points of one keyframe in its camera frame, metres."""
        return self.points_of(self.clouds[stamp])

    def points_of(self, mm: np.ndarray) -> np.ndarray:
        """(N, 3) camera-frame points of a kept cloud (millimetres), metres."""
        if self._rays is None or self._rays.shape[:2] != mm.shape:
            c = self.camera
            v, u = np.mgrid[
                0 : mm.shape[0] * self.step : self.step, 0 : mm.shape[1] * self.step : self.step
            ]
            self._rays = np.stack([(u - c.cx) / c.fx, (v - c.cy) / c.fy, np.ones(u.shape)], -1)
        ok = mm > 0
        return self._rays[ok] * (mm[ok].astype(np.float64) / 1000.0)[:, None]

    def place(self, stamps: np.ndarray, poses: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
        """(camera position, world points) of each kept cloud at its keyframe's current pose;
        culled keyframes have no pose and are left out."""
        by_stamp = {round(float(t), 6): T for t, T in zip(stamps, poses)}
        scans = []
        for stamp in self.clouds:
            T = by_stamp.get(round(stamp, 6))
            if T is not None:
                scans.append((T[:3, 3].copy(), placed(self.points_c(stamp), T)))
        return scans


def _camera_key(camera: CameraConfig, step: int) -> list[float]:
    """What a depth file's clouds depend on: the image size, intrinsics and the sampling."""
    c = camera
    return [c.width, c.height, c.fx, c.fy, c.cx, c.cy, step]


def map_depth_path(map_path: Path) -> Path:
    """Where the depth clouds of a saved map are kept: beside it."""
    return map_path.with_name(map_path.name + ".depth.npz")


def _cloud_counts(integrated: dict[float, Any], clouds: KeyframeClouds) -> dict[str, int]:
    """How many of the integrated clouds are keyframes' and how many frames'."""
    frames = {round(float(t), 6) for t in clouds.frame_poses}
    in_frames = sum(1 for key in integrated if key in frames)
    return {"keyframes": len(integrated) - in_frames, "frames": in_frames}


def nearest_index(positions: np.ndarray, position: np.ndarray) -> int:
    """The row of `positions` (N, 3), N > 0, nearest `position`."""
    return int(np.argmin(np.linalg.norm(positions - position, axis=1)))


def _near(poses: np.ndarray, T_w_c: np.ndarray, metres: float, degrees: float) -> np.ndarray:
    """(N,) whether each of `poses` (N, 4, 4) is within `metres` and `degrees` of T_w_c."""
    if not len(poses):
        return np.zeros(0, bool)
    near = np.linalg.norm(poses[:, :3, 3] - T_w_c[:3, 3], axis=1) <= metres
    # cos of the angle between rotations: (trace(R_i^T R) - 1) / 2
    cos = (np.einsum("nij,ij->n", poses[:, :3, :3], T_w_c[:3, :3]) - 1.0) / 2.0
    return near & (cos >= np.cos(np.radians(degrees)))


def _any_near(poses: np.ndarray, T_w_c: np.ndarray, metres: float, degrees: float) -> bool:
    """Whether any of `poses` (N, 4, 4) is within `metres` and `degrees` of T_w_c."""
    return bool(_near(poses, T_w_c, metres, degrees).any())


def placed(points_c: np.ndarray, T_w_c: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(points_c @ T_w_c[:3, :3].T + T_w_c[:3, 3])


def floor_entry(normal: Any, d: float, first_pose: np.ndarray) -> dict[str, Any]:
    return {
        "normal": [float(v) for v in normal],
        "d": float(d),
        "camera_height": float(np.dot(normal, first_pose[:3, 3]) + d),
    }


# Depth read in the wrong units scales the whole map (tracking is consistent in any units):
# a TUM file (5000 per metre) read as millimetres is 5 times too far, the other way round 5
# times too near; decimetres and metres mixed up, 10.
UNIT_ERRORS = (5.0, 0.2, 10.0, 0.1)


def floor_at_other_scale(
    points: np.ndarray, first_pose: np.ndarray, depth_scale: float
) -> str | None:
    """When no floor is found: whether one would be with the map scaled by a usual unit error
    (the floor is looked for 0.9-2.2 m below the camera, where a worn camera is), as a
    sentence naming the depth_scale that would find it; None if no scale finds one."""
    from semnav import _core

    up = list(-first_pose[:3, 1])
    for scale in UNIT_ERRORS:
        fit = _core.fit_floor(
            np.ascontiguousarray(points * scale), up, list(first_pose[:3, 3] * scale)
        )
        if fit is not None:
            normal, d = np.asarray(fit[0]), float(fit[1])
            height = float(normal @ (first_pose[:3, 3] * scale) + d) / scale
            likely = suggested_depth_scale(depth_scale / scale) or f"{depth_scale / scale:g}"
            return (
                f"with depth {scale:g} times {'farther' if scale > 1 else 'nearer'} there "
                f"would be a floor {height * scale:.2f} m below the camera ({height:.2f} m as "
                f"read): if the camera is worn, its depth_scale is likely {likely} (this run's "
                f"{depth_scale:g}), and every distance said is off by as much"
            )
    return None


COMMON_DEPTH_SCALES = (1.0, 1000.0, 4000.0, 5000.0, 10000.0)  # metres, mm, 0.25 mm, TUM, 0.1 mm


def suggested_depth_scale(value: float) -> str | None:
    """The common depth_scale nearest `value` (by ratio), if within 25 % of it; None when no
    usual unit is near (then only the factor is told)."""
    common = min(COMMON_DEPTH_SCALES, key=lambda c: abs(np.log(value / c)))
    return f"{common:g}" if abs(value / common - 1.0) < 0.25 else None


def fit_floor(
    points: np.ndarray,
    first_pose: np.ndarray,
    scans: list[tuple[np.ndarray, np.ndarray]] | None = None,
) -> tuple[np.ndarray, float] | None:
    """The floor (unit normal up, d) of the placed clouds, or None; the first camera's image up
    is the only prior. RANSAC over the whole cloud first: it needs the floor to hold 5 % of the
    points, and a long walk's can hold less (a localised redkitchen walk: 5.0 %, found for
    5 of 16 seeds). Then `scans` (camera position, points) in groups of FLOOR_PART_SCANS (the
    last takes the rest), each seen from its own first camera, where views of the floor are a
    larger share: of the floors found, the one most parts agree on (two at least), refined by
    least squares on the whole cloud."""
    from semnav import _core

    up = list(-first_pose[:3, 1])  # image up of the first keyframe: roughly up for a worn camera
    fit = _core.fit_floor(points, up, list(first_pose[:3, 3]))
    if fit is not None:
        return np.asarray(fit[0]), float(fit[1])
    scans = scans or []
    if len(scans) < 2 * FLOOR_PART_SCANS:  # fewer than two parts: none could confirm another
        return None
    config = _core.FloorFitConfig()
    found = []  # (normal, d, the part's camera)
    starts = list(range(0, len(scans) - FLOOR_PART_SCANS + 1, FLOOR_PART_SCANS))
    for k, start in enumerate(starts):
        part = scans[start : starts[k + 1] if k + 1 < len(starts) else len(scans)]  # the rest
        fit = _core.fit_floor(np.concatenate([p for _, p in part]), up, list(part[0][0]))
        if fit is not None:
            found.append((np.asarray(fit[0]), float(fit[1]), np.asarray(part[0][0])))

    def same(f: tuple[np.ndarray, float, np.ndarray], g: tuple[np.ndarray, float, Any]) -> bool:
        """One level, as the fit tells levels apart (at f's camera)."""
        height = abs((f[0] @ f[2] + f[1]) - (g[0] @ f[2] + g[1]))
        tilt = np.degrees(np.arccos(np.clip(f[0] @ g[0], -1.0, 1.0)))
        return tilt <= config.level_tolerance_deg and height <= config.level_gap_m

    # The floor at least two parts found, the most, then the best supported: a part where the
    # camera went low can take a counter top for its floor, and a counter can hold more of
    # the whole cloud than the floor does. One part alone is not believed.
    votes = [sum(same(f, g) for g in found) for f in found]
    if not votes or max(votes) < 2:
        return None
    sample = points[:: max(1, len(points) // 200_000)]
    normal, d, _ = max(
        zip(found, votes),
        key=lambda fv: (fv[1], int(np.sum(np.abs(sample @ fv[0][0] + fv[0][1]) < 0.03))),
    )[0]
    for _ in range(3):  # least squares on its inliers until it settles (a part's is rough)
        refined = refine_plane(sample, normal, d)
        if refined is None:
            break
        normal, d = refined
    return normal, d


def build_navigation(
    points: np.ndarray,
    first_pose: np.ndarray,
    scans: list[tuple[np.ndarray, np.ndarray]] | None = None,
) -> dict[str, Any] | None:
    """Floor, classified voxels and objects; None when no floor is found. `scans`, the clouds
    the points were concatenated from, are where the floor is looked for if not in the whole."""
    from semnav import _core

    points = np.ascontiguousarray(points, dtype=np.float64)
    if len(points) < 100:
        return None
    floor = fit_floor(points, first_pose, scans)
    if floor is None:
        return None
    normal, d = floor
    nav = _core.NavigationMap(normal, d)
    nav.integrate(points)
    voxels = nav.voxels()
    names = list(_core.NAV_CLASSES)
    counts = np.bincount(voxels["cls"], minlength=len(names))
    return {
        "floor": floor_entry(normal, d, first_pose),
        "voxels": voxels,
        "voxels_by_class": {names[i]: int(c) for i, c in enumerate(counts) if c},
        "objects": nav.objects(),
        "class_names": names,
        "map": nav,
    }


def build_octree(
    scans: list[tuple[np.ndarray, np.ndarray]],
    nav: Any,
    voxel: float = 0.05,
    max_range: float = 6.0,
) -> Any:
    """The OctoMap occupancy octree of the scans (free space by ray casting from each camera),
    each occupied voxel voting for its navigation class."""
    from semnav import _core

    tree = _core.SemanticOctree(voxel, max_range)
    for origin, points in scans:
        points = np.ascontiguousarray(points, dtype=np.float64)
        tree.insert(list(origin), points, nav.classify_points(points))
    return tree


def visible_objects(
    objects: list[dict[str, Any]],
    T_w_c: np.ndarray,
    camera: CameraConfig,
    floor_normal: np.ndarray,
    max_distance: float = 6.0,
) -> list[dict[str, Any]]:
    """Objects whose centroid the camera at T_w_c sees (in front, inside the image, within
    max_distance), nearest first, each with its position in the camera frame and, on the floor
    plane, its distance and bearing from the camera's heading (degrees, negative = left)."""
    wearer = WearerFrame.from_pose(T_w_c, floor_normal)
    R, t = T_w_c[:3, :3], T_w_c[:3, 3]
    out = []
    for o in objects:
        c = np.asarray(o["centroid"], dtype=float)
        p_c = R.T @ (c - t)
        if p_c[2] <= 0.1:
            continue
        u = camera.fx * p_c[0] / p_c[2] + camera.cx
        v = camera.fy * p_c[1] / p_c[2] + camera.cy
        if not (0 <= u < camera.width and 0 <= v < camera.height):
            continue
        bearing, distance = wearer.bearing_distance(c)
        if distance > max_distance:
            continue
        out.append({**o, "p_c": p_c.tolist(), "distance": distance, "bearing_deg": bearing})
    return sorted(out, key=lambda o: o["distance"])


def object_entry(o: dict[str, Any]) -> dict[str, Any]:
    """One object as objects.json holds it."""
    entry = {
        "id": o.get("track_id", o["id"]),
        "class": o["kind"],
        "source": o.get("source", "geometry"),
        "observations": o.get("observations", 1),
        "first_seen": o.get("first_seen"),
        "last_seen": o.get("last_seen"),
        "centroid": [round(v, 4) for v in o["centroid"]],
        "extent": [round(v, 4) for v in o["extent"]],
        "axis": [round(v, 4) for v in o["axis"]],
        "top_height": round(o["top"], 3),
        "bottom_height": round(o["bottom"], 3),
        "footprint_m2": round(
            o["cells"] * 0.05 * 0.05 if o.get("cells") else o["extent"][0] * o["extent"][1], 3
        ),
    }
    if o.get("steps"):
        entry["steps"] = o["steps"]
    if "confidence" in o:  # named by the network
        entry["confidence"] = round(o["confidence"], 3)
        entry["points"] = o["points"]
        entry["keyframes_observing"] = o["observations_in_map"]
    return entry


def write_objects(folder: Path, navigation: dict[str, Any], live: bool = False) -> None:
    """objects.json (atomic): the floor and every object; `live` while the run goes on."""
    document = {
        "frame": "world (the run's map frame, metres); heights above the floor",
        "live": live,
        "keyframes": navigation.get("keyframes"),  # depth clouds the map is built from,
        "frames": navigation.get("frames", 0),  # of keyframes and of frames (a loaded map)
        "floor": navigation["floor"],
        "objects": [object_entry(o) for o in navigation["objects"]],
    }
    write_json(folder / "objects.json", document)


def write_outputs(
    folder: Path, navigation: dict[str, Any], trajectory: np.ndarray, octree: Any = None
) -> list[str]:
    """objects.json, navigation_voxels.ply, semantic_top_view.png and, with an octree,
    octomap.ot; returns their names."""
    write_objects(folder, navigation)
    _write_voxel_ply(folder / "navigation_voxels.ply", navigation)
    _top_view(folder / "semantic_top_view.png", navigation, trajectory)
    written = ["objects.json", "navigation_voxels.ply", "semantic_top_view.png"]
    if octree is not None:
        names = navigation["class_names"]
        octree.write(str(folder / "octomap.ot"), nav_palette(names).tolist())
        written.append("octomap.ot")
    return written


def _write_voxel_ply(path: Path, navigation: dict[str, Any]) -> None:
    voxels, names = navigation["voxels"], navigation["class_names"]
    palette = nav_palette(names)
    comment = f"semnav navigation voxels (5 cm); nav_class: index into {json.dumps(names)}"
    cls = voxels["cls"]
    write_ply(path, voxels["xyz"], palette[cls], "nav_class", cls, comment)


def _top_view(path: Path, navigation: dict[str, Any], trajectory: np.ndarray) -> None:
    """The map seen from above the floor: voxels by class, objects named, the trajectory."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    def along_floor(points: Any) -> np.ndarray:  # the map's own floor axes
        p = np.ascontiguousarray(np.reshape(points, (-1, 3)), dtype=np.float64)
        return navigation["map"].to_floor(p)[:, :2]

    voxels, names = navigation["voxels"], navigation["class_names"]
    xy = along_floor(voxels["xyz"])
    fig, ax = plt.subplots(figsize=(7, 7), dpi=110)
    order = ["floor", "drop-off", "step up", "wall", "obstacle", "overhang"]
    for name in order:
        mask = voxels["cls"] == names.index(name)
        if mask.any():
            colour = np.array(NAV_COLOURS[name]) / 255
            ax.scatter(*xy[mask].T, s=2, color=colour, label=name, marker="s")
    if len(trajectory):
        ax.plot(*along_floor(trajectory).T, "-", color="black", lw=1, label="camera")
    for o in navigation["objects"]:
        ax.annotate(o["kind"], tuple(along_floor(o["centroid"])[0]), fontsize=7, ha="center")
    ax.set_aspect("equal")
    ax.set_xlabel("m")
    ax.set_ylabel("m")
    ax.legend(loc="upper right", fontsize=7, markerscale=4)
    ax.set_title("Navigation map, seen from above the floor")
    image = io.BytesIO()
    fig.savefig(image, format="png", bbox_inches="tight")
    plt.close(fig)
    write_bytes_atomically(path, image.getvalue())


def background_priority(niceness: int = 10) -> None:
    """Lowers the calling thread's CPU priority (Linux threads are tasks with their own nice
    value), so tracking wins the core when a worker and tracking both want it."""
    import os

    try:
        os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), niceness)
    except (AttributeError, OSError):  # not Linux, or not allowed: run at normal priority
        pass


class ObjectTracks:
    """Stable ids for objects across rebuilds of the navigation map: an object is the same as
    one seen before when it has the same kind and its centroid is within `match_m`; it keeps
    its id, first-seen time and a count of the rebuilds that found it (its confidence grows
    with that count)."""

    def __init__(self, match_m: float = 0.4) -> None:
        self.match_m = match_m
        self.next_id = 0
        self.known: list[dict[str, Any]] = []

    def update(self, objects: list[dict[str, Any]], stamp: float) -> list[dict[str, Any]]:
        out, used = [], set()
        for o in objects:
            c = np.asarray(o["centroid"])
            best, best_d = None, self.match_m
            for k, old in enumerate(self.known):
                d = float(np.linalg.norm(np.asarray(old["centroid"]) - c))
                if k not in used and old["kind"] == o["kind"] and d < best_d:
                    best, best_d = k, d
            if best is None:
                track = {"track_id": self.next_id, "first_seen": stamp, "observations": 0}
                self.next_id += 1
            else:
                used.add(best)
                old = self.known[best]
                track = {k: old[k] for k in ("track_id", "first_seen", "observations")}
            track["observations"] += 1
            out.append({**o, **track, "last_seen": stamp})
        # Objects not found this time stay known (they may be out of view, not gone).
        kept = [old for k, old in enumerate(self.known) if k not in used]
        self.known = out + kept
        return out


def moved(A: np.ndarray, B: np.ndarray, metres: float, degrees: float) -> bool:
    """Whether two poses differ by more than `metres` or `degrees`."""
    return not _any_near(A[None], B, metres, degrees)


def refine_plane(
    points: np.ndarray, normal: np.ndarray, d: float, within: float = 0.03, min_points: int = 500
) -> tuple[np.ndarray, float] | None:
    """Least squares on the points within `within` of the plane (n.p + d = 0), the normal kept
    on the same side; None when too few points lie on it."""
    near = points[np.abs(points @ normal + d) < within]
    if len(near) < min_points:
        return None
    centre = near.mean(axis=0)
    refined = np.linalg.svd(near - centre, full_matrices=False)[2][2]
    refined = refined if refined @ normal > 0 else -refined
    return refined, float(-refined @ centre)


class LiveNavigation:
    """The navigation map kept current while the run goes on, at the cost of the keyframes
    that changed: a new keyframe's cloud is integrated, one that bundle adjustment or a loop
    closure moved by more than `move_m` / `move_deg` is taken back at its old pose and
    integrated at the new one, a culled one is taken back. The floor is fitted once there are
    points enough (RANSAC, as at the end) and refined by least squares on its inliers every
    `refit_every` keyframes, on at most `fit_points` points; only a refinement that moves it
    (more than 1° or 2 cm under the first camera) rebuilds the map. A full rebuild per keyframe took ~0.35 s of the second core on redkitchen."""

    def __init__(
        self,
        clouds: KeyframeClouds,
        move_m: float = 0.02,
        move_deg: float = 1.0,
        refit_every: int = 10,
        fit_points: int = 150_000,
    ) -> None:
        self.clouds = clouds
        self.move_m, self.move_deg = move_m, move_deg
        self.refit_every, self.fit_points = refit_every, fit_points
        self.map: Any = None
        self.floor: tuple[np.ndarray, float] | None = None
        # stamp -> (the pose it is integrated at, its cloud): the cloud kept here too, since a
        # frame's may be dropped from `clouds` (its cap) while integrated
        self._integrated: dict[float, tuple[np.ndarray, np.ndarray]] = {}
        self._since_fit = 0
        self.counts = {"integrated": 0, "reintegrated": 0, "removed": 0, "floor_refits": 0,
                       "rebuilds": 0}  # fmt: skip

    def update(self, stamps: np.ndarray, poses: np.ndarray) -> dict[str, Any] | None:
        """Brings the map up to the keyframes' current poses; the scene (floor, objects,
        keyframes) or None while no floor has been found."""
        clouds = self.clouds.snapshot()
        kept = {round(c, 6) for c in clouds.clouds}
        current = {
            round(float(t), 6): (float(t), T)
            for t, T in zip(stamps, poses)
            if round(float(t), 6) in kept
        }
        if not current:
            return None
        first = min(current.values(), key=lambda tT: tT[0])[1]
        if self.map is None or self._since_fit >= self.refit_every:
            self._fit_floor(clouds, current, first)
            if self.map is None:
                return None
        for key in [k for k in self._integrated if k not in current]:  # culled or dropped
            T_old, mm = self._integrated.pop(key)
            self.map.remove(placed(clouds.points_of(mm), T_old))
            self.counts["removed"] += 1
        for key, (stamp, T) in sorted(current.items()):
            old = self._integrated.get(key)
            if old is not None and not moved(old[0], T, self.move_m, self.move_deg):
                continue
            mm = clouds.clouds[stamp]
            points_c = clouds.points_of(mm)
            if old is not None:
                self.map.remove(placed(clouds.points_of(old[1]), old[0]))
                self.counts["reintegrated"] += 1
            else:
                self.counts["integrated"] += 1
                self._since_fit += 1
            self.map.integrate(placed(points_c, T))
            self._integrated[key] = (T.copy(), mm)
        normal, d = self.floor
        return {
            "floor": floor_entry(normal, d, first),
            "objects": self.map.objects(),
            **_cloud_counts(self._integrated, clouds),
            "map": self.map,
        }

    def _fit_floor(
        self, clouds: KeyframeClouds, current: dict[float, tuple[float, np.ndarray]], first: Any
    ) -> None:
        from semnav import _core

        self._since_fit = 0
        every = max(1, len(current) * 19200 // self.fit_points)  # subsampled before placing
        scans = [
            (T[:3, 3], placed(clouds.points_c(t)[::every], T))
            for t, T in sorted(current.values(), key=lambda tT: tT[0])
        ]
        points = np.concatenate([p for _, p in scans])
        if len(points) < 100:
            return
        refined = refine_plane(points, *self.floor) if self.floor is not None else None
        if refined is not None:  # refined, not found again: RANSAC jitters by a degree or two
            normal, d = refined
            self.counts["floor_refits"] += 1
        else:  # the first floor, or the old one no longer holds points (another map)
            fit = fit_floor(points, first, scans)
            if fit is None:
                return
            normal, d = fit
        if self.floor is not None:
            tilt = np.degrees(np.arccos(np.clip(normal @ self.floor[0], -1.0, 1.0)))
            shift = abs(
                (normal @ first[:3, 3] + d) - (self.floor[0] @ first[:3, 3] + self.floor[1])
            )
            if tilt <= 1.0 and shift <= 0.02:
                return  # the map's floor stands
        self.floor = (normal, d)
        self.map = _core.NavigationMap(list(normal), d)
        self._integrated = {}
        self.counts["rebuilds"] += 1


class SceneWorker:
    """Keeps the navigation map current on a thread as keyframes arrive (at most every
    `min_interval_s`), so the objects are there during the run, not only at its end.
    `latest()` is the newest scene: floor, objects with stable ids (geometry and, through
    `extra_objects`, things the network named), the keyframe count. With `folder`, each update
    also rewrites FOLDER/objects.json (atomic, "live": true), so `semnav ask` answers mid-run."""

    def __init__(
        self,
        clouds: KeyframeClouds,
        poses: Any,
        min_interval_s: float = 1.0,
        folder: Path | None = None,
        extra_objects: Any = None,
    ) -> None:
        self._live = LiveNavigation(clouds)
        self._poses = poses  # () -> (stamps, T_w_c) of the current keyframes
        self._min_interval_s = min_interval_s
        self._folder = folder
        self._extra = extra_objects  # (floor normal) -> learned objects, or None
        self._tracks = ObjectTracks()
        self._lock = threading.Condition()
        self._pending = False
        self._closed = False
        self._latest: dict[str, Any] | None = None
        self.rebuilds: list[float] = []  # seconds each update took
        self._thread = threading.Thread(target=self._loop, name="semnav-scene", daemon=True)
        self._thread.start()

    @property
    def counts(self) -> dict[str, int]:
        return dict(self._live.counts)

    def keyframe_added(self) -> None:
        with self._lock:
            self._pending = True
            self._lock.notify()

    def track(self, objects: list[dict[str, Any]], stamp: float) -> list[dict[str, Any]]:
        """Gives `objects` (a final rebuild) the ids of the objects seen during the run."""
        with self._lock:
            return self._tracks.update(objects, stamp)

    def latest(self) -> dict[str, Any] | None:
        with self._lock:
            return self._latest

    def close(self) -> None:
        with self._lock:
            self._closed = True
            self._lock.notify()
        join_or_leave(self._thread, "the navigation scene")

    def _loop(self) -> None:
        import time

        background_priority()
        last = -1e9
        while True:
            with self._lock:
                while not self._pending and not self._closed:
                    self._lock.wait()
                if self._closed:
                    return
                self._pending = False
            wait = self._min_interval_s - (time.monotonic() - last)
            if wait > 0:
                with self._lock:  # woken early by close()
                    self._lock.wait_for(lambda: self._closed, timeout=wait)
                    if self._closed:
                        return
            last = time.monotonic()
            try:
                self._update()
            except Exception as error:  # noqa: BLE001 - the run goes on without a live scene
                log.warning("live navigation update failed: %s", error)
            self.rebuilds.append(time.monotonic() - last)

    def _update(self) -> None:
        stamps, poses = self._poses()
        if not len(poses):
            return
        scene = self._live.update(stamps, poses)
        if scene is None:
            return
        objects = scene["objects"]
        if self._extra is not None:
            objects = objects + self._extra(
                np.asarray(scene["floor"]["normal"]), scene["floor"]["d"]
            )
        stamp = float(max(stamps))
        with self._lock:
            tracked = self._tracks.update(objects, stamp)
            self._latest = {
                "floor": scene["floor"],
                "objects": tracked,
                "keyframes": scene["keyframes"],
                "frames": scene["frames"],
            }
        if self._folder is not None:
            write_objects(self._folder, self._latest, live=True)
