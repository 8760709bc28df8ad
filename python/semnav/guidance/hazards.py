"""Hazards in the walking corridor, from each frame's depth (not the map: a warning cannot wait
for the next map rebuild).

The corridor is the body's width (0.6 m) along its heading, 0.1-2.0 m above the floor, up to
2.5 m ahead. In it: an obstacle (anything 0.1-1.2 m high: a cane may find it, but the wearer
should not have to), an overhang (something 1.2-2.0 m high with free space under it: head
height, what a white cane misses), a drop-off (the floor stepping down more than 0.1 m: stairs
down, a platform edge). Points are located in the wearer's frame with the map's floor plane.
A hazard must be seen in two frames before it is reported, and is remembered for a while
after it leaves the view (an overhang leaves a chest camera's view as the wearer comes close).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from semnav.config import CameraConfig
from semnav.wearer import WearerFrame

SAFETY_ORDER = {"overhang": 0, "drop-off": 1, "obstacle": 2}  # what a cane misses first


@dataclass(frozen=True)
class CorridorSettings:
    half_width: float = 0.3  # body width 0.6 m
    min_height: float = 0.1
    overhang_min: float = 1.2
    max_height: float = 2.0
    ahead: float = 2.5  # warnings for what is this close
    look_ahead: float = 3.5  # seen (and confirmed) this far, so a warning is ready at 2.5 m
    drop: float = 0.1  # lower than this below the floor is a drop-off, at the feet
    drop_per_m: float = 0.02  # ... and this much more per metre ahead (depth noise, tilt)
    floor_tolerance: float = 0.05
    bin_m: float = 0.1
    min_points: int = 4  # per 10 cm bin, at every 8th pixel
    step: int = 8  # pixels between depth samples
    confirm_frames: int = 2
    match_m: float = 0.5  # the same hazard in another frame
    memory_s: float = 3.0  # kept this long out of view


@dataclass
class Hazard:
    kind: str  # "obstacle", "overhang" or "drop-off"
    position_w: np.ndarray  # the nearest point of it, at camera height
    distance: float  # metres ahead along the floor
    bearing_deg: float
    height: tuple[float, float]  # lowest and highest seen, above the floor
    exact: bool = True  # False: its near edge is out of view (only a bound)
    id: int = -1
    seen: int = 1
    first_seen: float = 0.0
    last_seen: float = 0.0

    @property
    def priority(self) -> int:
        return SAFETY_ORDER[self.kind]


class CorridorDetector:
    """Hazards in one depth frame."""

    def __init__(self, camera: CameraConfig, settings: CorridorSettings | None = None) -> None:
        self.settings = s = settings or CorridorSettings()
        v, u = np.mgrid[0 : camera.height : s.step, 0 : camera.width : s.step]
        self.rays = np.stack(
            [(u - camera.cx) / camera.fx, (v - camera.cy) / camera.fy, np.ones(u.shape)], -1
        ).astype(np.float32)

    def cloud(self, depth: np.ndarray, T_w_c: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(world points, their depth) of every `step`th pixel with a measurement."""
        z = depth[:: self.settings.step, :: self.settings.step]
        ok = np.isfinite(z) & (z > 0)
        p_c = self.rays[ok] * z[ok, None]
        return p_c.astype(np.float64) @ T_w_c[:3, :3].T + T_w_c[:3, 3], z[ok]

    def detect(
        self, p_w: np.ndarray, T_w_c: np.ndarray, floor: tuple[np.ndarray, float]
    ) -> list[Hazard]:
        """Hazards among one frame's world points (`cloud`), seen from T_w_c."""
        s = self.settings
        normal, d = np.asarray(floor[0], dtype=float), float(floor[1])
        wearer = WearerFrame.from_pose(T_w_c, normal)
        local = wearer.locate(p_w)
        ahead, right = local[:, 0], local[:, 1]
        height = p_w @ normal + d
        lane = (np.abs(right) <= s.half_width) & (ahead > 0.05) & (ahead <= s.look_ahead)
        ahead, right, height = ahead[lane], right[lane], height[lane]
        low = (height >= s.min_height) & (height < s.overhang_min)
        high = (height >= s.overhang_min) & (height <= s.max_height)
        # Depth noise and a floor a degree off grow with range: a drop-off must be deeper, and
        # better supported, than a few noisy floor points at grazing angles (redkitchen's
        # floor beyond a counter, 10-12 cm "below" the floor at 2.5 m, was one).
        below = height < -(s.drop + s.drop_per_m * ahead)
        floor_points = np.abs(height) <= s.floor_tolerance
        hazards = []

        def hazard(kind: str, mask: np.ndarray, distance: float) -> Hazard:
            lateral = float(np.median(right[mask]))
            h = height[mask]
            position = wearer.origin + wearer.forward * distance + wearer.right * lateral
            bearing = float(np.degrees(np.arctan2(lateral, distance)))
            return Hazard(kind, position, distance, bearing, (float(h.min()), float(h.max())))

        near_low = self._nearest(ahead[low])
        if near_low is not None:
            mask = low & (ahead <= near_low + 0.3)
            hazards.append(hazard("obstacle", mask, self._front(ahead[mask])))
        near_high = self._nearest(ahead[high])
        if near_high is not None:
            under = low & (ahead >= near_high - 0.1) & (ahead <= near_high + 0.3)
            if under.sum() < s.min_points:  # free space under it: head height
                mask = high & (ahead <= near_high + 0.3)
                hazards.append(hazard("overhang", mask, self._front(ahead[mask])))
        near_below = self._nearest(ahead[below], 3)
        if near_below is not None:
            # The first lower point seen is where a ray grazing the edge lands: with the
            # camera H above the floor and the lower level s below it, the edge is at
            # x * H / (H + s). The floor seen before it bounds the edge from below.
            mask = below & (ahead <= near_below + 0.3)
            first = self._front(ahead[mask])
            camera_height = float(normal @ T_w_c[:3, 3] + d)
            step_down = float(np.median(-height[mask]))
            edge = first * camera_height / (camera_height + step_down)
            before = floor_points & (ahead < first)
            found = hazard("drop-off", mask, min(edge, first))
            if before.any():
                found = hazard("drop-off", mask, min(max(edge, float(ahead[before].max())), first))
            else:  # the edge is below the view: only that it is nearer than this is known
                found.exact = False
            hazards.append(found)
        return hazards

    def _nearest(self, ahead: np.ndarray, support: int = 1) -> float | None:
        """Start of the nearest 10 cm bin holding enough points (depth noise is a few);
        `support` times more for what needs more evidence."""
        s = self.settings
        need = s.min_points * support
        if len(ahead) < need:
            return None
        counts = np.bincount((ahead / s.bin_m).astype(int))
        full = np.flatnonzero(counts >= need)
        return float(full[0] * s.bin_m) if len(full) else None

    def _front(self, ahead: np.ndarray) -> float:
        return float(np.percentile(ahead, 5))


@dataclass
class HazardTracker:
    """Hazards across frames: confirmed after `confirm_frames` sightings, with stable ids, and
    remembered (their distance updated from the pose) for `memory_s` out of view."""

    settings: CorridorSettings = field(default_factory=CorridorSettings)
    tracks: list[Hazard] = field(default_factory=list)
    next_id: int = 0

    def update(self, t: float, seen: list[Hazard], wearer: WearerFrame) -> list[Hazard]:
        s = self.settings
        matched: set[int] = set()
        for h in seen:
            best, best_d = None, s.match_m
            for k, old in enumerate(self.tracks):
                if k in matched or old.kind != h.kind:
                    continue
                step = old.position_w - h.position_w
                gap = float(np.linalg.norm(step - wearer.up * (wearer.up @ step)))
                if not h.exact:  # only a bound: the same edge if that one lies before it
                    ahead, right, _ = wearer.locate(old.position_w)[0]
                    if (
                        ahead <= h.distance + 0.1
                        and abs(right - wearer.locate(h.position_w)[0][1]) < s.match_m
                    ):
                        gap = 0.0
                if gap < best_d:
                    best, best_d = k, gap
            if best is None:
                h.id, h.first_seen, h.last_seen = self.next_id, t, t
                self.next_id += 1
                self.tracks.append(h)
                matched.add(len(self.tracks) - 1)
            else:
                old = self.tracks[best]
                h.id, h.seen, h.first_seen, h.last_seen = old.id, old.seen + 1, old.first_seen, t
                if not h.exact and old.exact:  # keep where its edge was last seen
                    h.position_w, h.exact = old.position_w, True
                    local = wearer.locate(h.position_w)[0]
                    h.distance = float(local[0])
                self.tracks[best] = h
                matched.add(best)
        kept = []
        for k, h in enumerate(self.tracks):
            if k not in matched:  # out of view: where it is now, seen from here
                if t - h.last_seen > s.memory_s:
                    continue
                local = wearer.locate(h.position_w)[0]
                h.distance = float(local[0])
                h.bearing_deg = float(np.degrees(np.arctan2(local[1], max(local[0], 1e-3))))
                if h.distance <= 0.0 or abs(local[1]) > s.half_width + 0.2:
                    continue  # passed it, or turned away from it
            kept.append(h)
        self.tracks = kept
        return sorted(
            (h for h in kept if h.seen >= s.confirm_frames and h.distance <= s.ahead),
            key=lambda h: (h.priority, h.distance),
        )
