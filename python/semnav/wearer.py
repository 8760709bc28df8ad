"""The wearer's frame: where things are relative to the body, on the floor plane.

A chest- or head-worn camera faces where the body faces, so the body's heading is the camera's
optical axis flattened onto the floor (the semantic map's up direction). Bearings are degrees
from that heading, negative to the left; distances are measured along the floor.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class WearerFrame:
    origin: np.ndarray  # the camera's position, world frame
    forward: np.ndarray  # unit heading on the floor plane
    right: np.ndarray  # unit, on the floor plane
    up: np.ndarray  # unit floor normal

    @classmethod
    def from_pose(cls, T_w_c: np.ndarray, up: np.ndarray) -> WearerFrame:
        n = np.asarray(up, dtype=float)
        n = n / np.linalg.norm(n)
        R = T_w_c[:3, :3]
        forward = R[:, 2] - n * n.dot(R[:, 2])
        if np.linalg.norm(forward) < 1e-6:  # looking straight down: image up is the heading
            forward = -R[:, 1] - n * n.dot(-R[:, 1])
        forward = forward / np.linalg.norm(forward)
        return cls(np.asarray(T_w_c[:3, 3], dtype=float), forward, np.cross(forward, n), n)

    def locate(self, points_w: np.ndarray) -> np.ndarray:
        """(N, 3) world points -> (N, 3): metres ahead, metres to the right, metres above the
        camera."""
        d = np.reshape(points_w, (-1, 3)) - self.origin
        return np.column_stack([d @ self.forward, d @ self.right, d @ self.up])

    def bearing_distance(self, point_w: np.ndarray) -> tuple[float, float]:
        """(bearing in degrees, negative = left; distance along the floor in metres)."""
        ahead, right, _ = self.locate(point_w)[0]
        return float(np.degrees(np.arctan2(right, ahead))), float(np.hypot(ahead, right))

    def locate_object(self, o: dict) -> tuple[float, float]:
        """(bearing to its middle, distance to the nearest point of its footprint) of a map
        object (centroid, axis, extent): where it is, and how far until one touches it."""
        c, axis = np.asarray(o["centroid"], float), np.asarray(o["axis"], float)
        side = np.cross(self.up, axis)
        q = self.origin - c
        a = np.clip(q @ axis, -o["extent"][0] / 2, o["extent"][0] / 2)
        b = np.clip(q @ side, -o["extent"][1] / 2, o["extent"][1] / 2)
        return self.bearing_distance(c)[0], self.bearing_distance(c + a * axis + b * side)[1]

    def yaw(self) -> float:
        """The heading's angle (radians) in a floor basis fixed by `up` alone, so that yaw
        differences between frames are turns of the body."""
        e1 = np.cross(self.up, [1.0, 0.0, 0.0])
        if np.linalg.norm(e1) < 0.1:
            e1 = np.cross(self.up, [0.0, 1.0, 0.0])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(self.up, e1)
        return float(np.arctan2(self.forward @ e2, self.forward @ e1))


def clock_hour(bearing_deg: float) -> int:
    """The clock face: 12 is ahead, 3 right, 9 left."""
    hour = round(bearing_deg / 30.0) % 12
    return 12 if hour == 0 else int(hour)
