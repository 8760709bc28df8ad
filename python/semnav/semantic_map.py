"""The semantic side of a run: which segmenter and class table, and the labelled map's
outputs (semantic_points.ply, the per-class summary in report.json)."""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from semnav.config import CameraConfig, SemanticsSettings, config_dir
from semnav.errors import ConfigError, OutputError, SemnavError, describe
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
    """Binary PLY of the map points: x y z (float32, world metres), red green blue (the
    class's colour, dark grey when unlabelled) and label (uchar, 255 = none). Atomic."""
    n = points["label"].size
    palette = np.array([classes.colour(i) for i in range(256)], np.uint8)
    record = np.dtype(
        [
            ("x", "<f4"),
            ("y", "<f4"),
            ("z", "<f4"),
            ("red", "u1"),
            ("green", "u1"),
            ("blue", "u1"),
            ("label", "u1"),
        ]  # fmt: skip
    )
    data = np.empty(n, record)
    xyz = points["xyz"].astype(np.float32)
    data["x"], data["y"], data["z"] = xyz[:, 0], xyz[:, 1], xyz[:, 2]
    rgb = palette[points["label"]]
    data["red"], data["green"], data["blue"] = rgb[:, 0], rgb[:, 1], rgb[:, 2]
    data["label"] = points["label"]
    header = (
        "ply\nformat binary_little_endian 1.0\n"
        f"comment semnav map points; label: index into {classes.classes} (255 = none)\n"
        f"element vertex {n}\nproperty float x\nproperty float y\nproperty float z\n"
        "property uchar red\nproperty uchar green\nproperty uchar blue\n"
        "property uchar label\nend_header\n"
    )
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        with tmp.open("wb") as file:
            file.write(header.encode())
            file.write(data.tobytes())
        tmp.replace(path)
    except OSError as error:
        tmp.unlink(missing_ok=True)
        raise OutputError(f"{path}: cannot write ({error.strerror})") from None
    return path


def read_semantic_ply(path: Path) -> dict[str, np.ndarray]:
    """Reads back what write_semantic_ply wrote (for tests and tools)."""
    raw = Path(path).read_bytes()
    end = raw.index(b"end_header\n") + len(b"end_header\n")
    record = np.dtype(
        [
            ("x", "<f4"),
            ("y", "<f4"),
            ("z", "<f4"),
            ("red", "u1"),
            ("green", "u1"),
            ("blue", "u1"),
            ("label", "u1"),
        ]  # fmt: skip
    )
    data = np.frombuffer(raw[end:], record)
    return {
        "xyz": np.stack([data["x"], data["y"], data["z"]], axis=1),
        "rgb": np.stack([data["red"], data["green"], data["blue"]], axis=1),
        "label": data["label"].copy(),
    }
