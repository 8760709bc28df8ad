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


def nav_palette(names: list[str]) -> np.ndarray:
    """(len(names), 3) uint8 RGB: row i is navigation class i's colour."""
    return np.array([NAV_COLOURS.get(n, NAV_COLOURS["unknown"]) for n in names], np.uint8)


@dataclass
class KeyframeClouds:
    """Sparse depth of each keyframe in its camera frame, placed at the end of the run."""

    camera: CameraConfig
    step: int = CLOUD_STEP
    clouds: dict[float, np.ndarray] = field(default_factory=dict)  # keyframe timestamp -> (N, 3)
    _lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    def snapshot(self) -> KeyframeClouds:
        """A copy that another thread may place while this one goes on adding."""
        with self._lock:
            return KeyframeClouds(self.camera, self.step, dict(self.clouds))

    def add(self, timestamp: float, depth: np.ndarray, max_depth: float) -> None:
        c = self.camera
        d = depth[:: self.step, :: self.step]
        v, u = np.mgrid[0 : depth.shape[0] : self.step, 0 : depth.shape[1] : self.step]
        ok = (d > 0) & (d < max_depth) & np.isfinite(d)
        z = d[ok].astype(np.float64)
        x = (u[ok] - c.cx) / c.fx * z
        y = (v[ok] - c.cy) / c.fy * z
        cloud = np.column_stack([x, y, z]).astype(np.float32)
        with self._lock:
            self.clouds[float(timestamp)] = cloud

    def place(self, stamps: np.ndarray, poses: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
        """(camera position, world points) of each kept cloud at its keyframe's current pose;
        culled keyframes have no pose and are left out."""
        by_stamp = {round(float(t), 6): T for t, T in zip(stamps, poses)}
        scans = []
        for stamp, cloud in self.clouds.items():
            T = by_stamp.get(round(stamp, 6))
            if T is not None:
                scans.append((T[:3, 3].copy(), cloud.astype(np.float64) @ T[:3, :3].T + T[:3, 3]))
        return scans


def build_navigation(points: np.ndarray, first_pose: np.ndarray) -> dict[str, Any] | None:
    """Floor, classified voxels and objects; None when no floor is found."""
    from semnav import _core

    points = np.ascontiguousarray(points, dtype=np.float64)
    if len(points) < 100:
        return None
    up = -first_pose[:3, 1]  # image up of the first keyframe: roughly up for a worn camera
    floor = _core.fit_floor(points, up, first_pose[:3, 3])
    if floor is None:
        return None
    normal, d = floor
    nav = _core.NavigationMap(normal, d)
    nav.integrate(points)
    voxels = nav.voxels()
    names = list(_core.NAV_CLASSES)
    counts = np.bincount(voxels["cls"], minlength=len(names))
    return {
        "floor": {
            "normal": [float(v) for v in normal],
            "d": float(d),
            "camera_height": float(np.dot(normal, first_pose[:3, 3]) + d),
        },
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


def write_outputs(
    folder: Path, navigation: dict[str, Any], trajectory: np.ndarray, octree: Any = None
) -> list[str]:
    """objects.json, navigation_voxels.ply, semantic_top_view.png and, with an octree,
    octomap.ot; returns their names."""
    objects = [
        {
            "id": o.get("track_id", o["id"]),
            "class": o["kind"],
            "source": "geometry",
            "observations": o.get("observations", 1),
            "first_seen": o.get("first_seen"),
            "last_seen": o.get("last_seen"),
            "centroid": [round(v, 4) for v in o["centroid"]],
            "extent": [round(v, 4) for v in o["extent"]],
            "axis": [round(v, 4) for v in o["axis"]],
            "top_height": round(o["top"], 3),
            "bottom_height": round(o["bottom"], 3),
            "footprint_m2": round(o["cells"] * 0.05 * 0.05, 3),
        }
        for o in navigation["objects"]
    ]
    write_json(
        folder / "objects.json",
        {
            "frame": "world (the run's map frame, metres); heights above the floor",
            "floor": navigation["floor"],
            "objects": objects,
        },
    )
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


class SceneWorker:
    """Rebuilds the navigation map on a thread as keyframes arrive (at most every
    `min_interval_s`), so the current objects are there during the run, not only at its end.
    `latest()` is the newest scene: floor, objects with stable ids, the keyframe count."""

    def __init__(self, clouds: KeyframeClouds, poses: Any, min_interval_s: float = 5.0) -> None:
        import threading

        self._clouds = clouds
        self._poses = poses  # () -> (stamps, T_w_c) of the current keyframes
        self._min_interval_s = min_interval_s
        self._tracks = ObjectTracks()
        self._lock = threading.Condition()
        self._pending = False
        self._closed = False
        self._latest: dict[str, Any] | None = None
        self.rebuilds: list[float] = []  # seconds each
        self._thread = threading.Thread(target=self._loop, name="semnav-scene", daemon=True)
        self._thread.start()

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
        self._thread.join()

    def _loop(self) -> None:
        import time

        background_priority()
        last = 0.0
        while True:
            with self._lock:
                while not self._pending and not self._closed:
                    self._lock.wait()
                if self._closed:
                    return
                self._pending = False
            wait = self._min_interval_s - (time.monotonic() - last)
            if wait > 0:
                time.sleep(wait)
            last = time.monotonic()
            try:
                self._rebuild()
            except Exception as error:  # noqa: BLE001 - the run goes on without a live scene
                log.warning("navigation rebuild failed: %s", error)
            self.rebuilds.append(time.monotonic() - last)

    def _rebuild(self) -> None:
        stamps, poses = self._poses()
        scans = self._clouds.snapshot().place(stamps, poses)
        if not scans or not len(poses):
            return
        navigation = build_navigation(np.concatenate([p for _, p in scans]), poses[0])
        if navigation is None:
            return
        stamp = float(max(stamps)) if len(stamps) else 0.0
        with self._lock:
            objects = self._tracks.update(navigation["objects"], stamp)
            self._latest = {
                "floor": navigation["floor"],
                "objects": objects,
                "keyframes": len(scans),
            }
