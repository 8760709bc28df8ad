"""Viewers for a run: `RerunViewer` (live with `semnav run --rerun`, or a .rrd file with
`--rerun-save`) and `NullViewer` (nothing). rerun-sdk is imported only when a viewer is asked
for; RERUN_ANALYTICS is set to 0 (no telemetry) before that.

Logged: the camera (pose and pinhole) and its image every frame, each keyframe's segmentation
overlay, and at the end the trajectory, labelled map points, navigation voxels and object boxes.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from semnav.errors import ConfigError


class NullViewer:
    def frame(
        self, index: int, timestamp: float, rgb: np.ndarray, T_w_c: np.ndarray | None
    ) -> None:
        pass

    def keyframe_labels(self, timestamp: float, labels: np.ndarray) -> None:
        pass

    def final(self, **outputs: Any) -> None:
        pass

    def close(self) -> None:
        pass


class RerunViewer(NullViewer):
    """Logs to a Rerun viewer it spawns (`spawn`) and/or to an .rrd file (`save`)."""

    def __init__(self, camera: Any, spawn: bool = False, save: Path | None = None,
                 class_colours: list[tuple[int, int, int]] | None = None) -> None:  # fmt: skip
        os.environ.setdefault("RERUN_ANALYTICS", "0")
        try:
            import rerun as rr
        except ImportError:
            raise ConfigError(
                "--rerun / --rerun-save need rerun-sdk: .venv/bin/pip install rerun-sdk"
            ) from None
        self.rr = rr
        self.rec = rr.RecordingStream("semnav")
        if save is not None:
            self.rec.save(str(save))
        if spawn:
            self.rec.spawn()
        self.camera = camera
        self.rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Y_DOWN, static=True)
        self.rec.log(
            "world/camera/image",
            rr.Pinhole(
                focal_length=[camera.fx, camera.fy],
                principal_point=[camera.cx, camera.cy],
                width=camera.width,
                height=camera.height,
            ),
            static=True,
        )
        if class_colours:
            self.rec.log(
                "world/camera/image/labels",
                rr.AnnotationContext([(i, "", c) for i, c in enumerate(class_colours)]),
                static=True,
            )

    def _time(self, index: int, timestamp: float) -> None:
        self.rec.set_time("frame", sequence=index)
        self.rec.set_time("time", duration=float(timestamp))

    def frame(
        self, index: int, timestamp: float, rgb: np.ndarray, T_w_c: np.ndarray | None
    ) -> None:
        rr = self.rr
        self._time(index, timestamp)
        if T_w_c is not None:
            self.rec.log(
                "world/camera", rr.Transform3D(translation=T_w_c[:3, 3], mat3x3=T_w_c[:3, :3])
            )
        self.rec.log("world/camera/image/rgb", rr.Image(rgb[::2, ::2]).compress(jpeg_quality=75))

    def keyframe_labels(self, timestamp: float, labels: np.ndarray) -> None:
        self.rec.log("world/camera/image/labels", self.rr.SegmentationImage(labels))

    def final(self, **outputs: Any) -> None:
        rr = self.rr
        trajectory = outputs.get("trajectory")
        if trajectory is not None and len(trajectory):
            self.rec.log("world/trajectory", rr.LineStrips3D([trajectory]), static=True)
        points = outputs.get("points")
        if points is not None and len(points["xyz"]):
            self.rec.log(
                "world/map_points",
                rr.Points3D(points["xyz"], colors=points["colours"], radii=0.01),
                static=True,
            )
        voxels = outputs.get("voxels")
        if voxels is not None and len(voxels["xyz"]):
            self.rec.log(
                "world/voxels",
                rr.Boxes3D(
                    centers=voxels["xyz"],
                    half_sizes=[0.025] * 3,
                    colors=voxels["colours"],
                    fill_mode="solid",
                ),  # fmt: skip
                static=True,
            )
        objects = outputs.get("objects") or []
        if objects:
            self.rec.log(
                "world/objects",
                rr.Boxes3D(
                    centers=[o["box_centre"] for o in objects],
                    half_sizes=[o["half_sizes"] for o in objects],
                    quaternions=[o["quaternion"] for o in objects],
                    labels=[o["kind"] for o in objects],
                ),
                static=True,
            )

    def close(self) -> None:
        self.rec.flush()
        self.rec.disconnect()


def object_boxes(objects: list[dict], floor_normal: np.ndarray) -> list[dict]:
    """Oriented boxes of navigation objects: long axis, the floor normal, and their cross."""
    from scipy.spatial.transform import Rotation

    out = []
    n = np.asarray(floor_normal, dtype=float)
    for o in objects:
        a = np.asarray(o["axis"], dtype=float)
        b = np.cross(n, a)
        R = np.column_stack([a, b, n])
        centre = np.asarray(o["centroid"], dtype=float)
        height = o["extent"][2]
        if o["kind"] in ("table-height surface", "seat"):  # centroid is the top: box below it
            centre = centre - n * height / 2
        out.append({
            "kind": o["kind"],
            "box_centre": centre,
            "half_sizes": np.asarray(o["extent"], dtype=float) / 2,
            "quaternion": Rotation.from_matrix(R).as_quat(),
        })  # fmt: skip
    return out
