"""The semantic side of a run: which segmenter and class table, and the labelled map's
outputs (semantic_points.ply, the per-class summary in report.json)."""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from semnav.config import CameraConfig, SemanticsSettings, config_dir
from semnav.errors import ConfigError, SemnavError, describe
from semnav.outputs import read_ply, write_ply
from semnav.segmentation.classes import ClassTable, load_class_table

log = logging.getLogger("semnav")


def default_model() -> Path:
    """The shipped segmentation model."""
    packaged = Path(__file__).parent / "models" / "enets_camvid.onnx"
    return packaged if packaged.is_file() else config_dir().parent / "models" / "enets_camvid.onnx"


@dataclass
class Segmentation:
    """A loaded segmenter and the class table its labels mean."""

    segmenter: Any
    classes: ClassTable
    scene: str
    model: Path

    def believed(self) -> list[bool]:
        return self.classes.believed(self.scene)


def open_segmentation(
    settings: SemanticsSettings,
    camera: CameraConfig,
    model: Path | None = None,
    class_table: str | Path | None = None,
) -> tuple[Segmentation | None, str | None]:
    """(segmentation, None), or (None, why not) when the run must go on without labels (no
    model file, a model that does not load or does not fit the camera). A class table that
    does not match the model is a ConfigError: the labels would mean other classes."""
    from semnav.segmentation.segmenter import OnnxSegmenter

    if not settings.segment:
        return None, "segmentation off (--no-segment or semantics.segment: false)"
    path = Path(model) if model is not None else default_model()
    try:
        segmenter = OnnxSegmenter(path, threads=settings.threads)
    except SemnavError as error:
        return None, f"segmentation off: {describe(error)}"
    meta = segmenter.session.get_modelmeta().custom_metadata_map
    table_name = class_table or meta.get("semnav.class_table") or None
    if table_name is None:
        classes = ClassTable(name=path.stem, classes=segmenter.class_names)
    else:
        classes = load_class_table(table_name)
    if classes.classes != segmenter.class_names:
        raise ConfigError(
            f"{path}: model classes {segmenter.class_names} do not match the class table "
            f"'{classes.name}' {classes.classes}"
        )
    if segmenter.width > camera.width or segmenter.height > camera.height:
        return None, (
            f"segmentation off: {path} takes {segmenter.width}x{segmenter.height} images, "
            f"larger than the {camera.width}x{camera.height} camera"
        )
    return Segmentation(segmenter, classes, settings.scene, path), None


def semantic_summary(points: dict[str, np.ndarray], classes: ClassTable) -> dict[str, Any]:
    """Labelled map points per class name (only classes that have any)."""
    labels = points["label"]
    counts = np.bincount(labels[labels != 255], minlength=classes.num_classes)
    return {
        "map_points": int(labels.size),
        "labelled_points": int((labels != 255).sum()),
        "points_by_class": {
            classes.classes[i]: int(c) for i, c in enumerate(counts[: classes.num_classes]) if c
        },
    }


def write_semantic_ply(path: Path, points: dict[str, np.ndarray], classes: ClassTable) -> Path:
    """Binary PLY of the map points: x y z (world metres), red green blue (the class's colour,
    dark grey when unlabelled) and label (255 = none). Atomic."""
    palette = classes.palette()
    comment = f"semnav map points; label: index into {classes.classes} (255 = none)"
    labels = points["label"]
    return write_ply(path, points["xyz"], palette[labels], "label", labels, comment)


def read_semantic_ply(path: Path) -> dict[str, np.ndarray]:
    """Reads back what write_semantic_ply wrote (for tests and tools)."""
    return read_ply(path, "label")


def labelled_objects(
    points: dict[str, np.ndarray],
    classes: ClassTable,
    scene: str,
    floor_normal: np.ndarray,
    floor_d: float,
    link: float = 0.5,
    min_points: int = 5,
    map_id: int | None = None,
) -> list[dict[str, Any]]:
    """Objects the network named: labelled map points of the table's `things` believed in
    `scene` (a pole, a sign; never indoors with a street-trained table), clustered per class,
    of the atlas map `map_id` only. Classes that move (`dynamic`: a pedestrian, a car) make
    none: their points are not the static map's, and one gone by would be announced.
    Each has the geometry objects' fields (kind = class name, source "labels", heights above
    the floor) plus its point count and confidence (mean share of the votes)."""
    from semnav import _core

    believed = classes.believed(scene)
    wanted = [
        i
        for i, name in enumerate(classes.classes)
        if name in classes.things and name not in classes.dynamic and believed[i]
    ]
    keep = np.ones(len(points["label"]), bool)
    if map_id is not None and "map_id" in points:
        keep = points["map_id"] == map_id  # another map's points are in another frame
    if not wanted or not keep.any():
        return []
    found = _core.cluster_labelled_points(
        np.ascontiguousarray(points["xyz"][keep], dtype=np.float64),
        np.ascontiguousarray(points["label"][keep], dtype=np.uint8),
        np.ascontiguousarray(points["share"][keep], dtype=np.float32),
        np.ascontiguousarray(points["observations"][keep], dtype=np.int32),
        wanted,
        list(floor_normal),
        link,
        min_points,
    )
    out = []
    for k, o in enumerate(found):
        height = float(np.dot(floor_normal, o["centroid"]) + floor_d)
        out.append(
            {
                "id": k,
                "kind": classes.classes[o["label"]],
                "source": "labels",
                "centroid": o["centroid"],
                "extent": o["extent"],
                "axis": o["axis"],
                "top": height + o["extent"][2] / 2,
                "bottom": height - o["extent"][2] / 2,
                "cells": 0,
                "points": o["points"],
                "confidence": o["confidence"],
                "observations_in_map": o["observations"],
            }
        )
    return out
