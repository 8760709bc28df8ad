"""Keyframe segmentation and label fusion in the running system (issue 10, first half)."""

from __future__ import annotations

import json
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
import semnav
from semnav.config import SystemConfig
from semnav.pipeline import run_sequence
from semnav.segmentation.classes import ClassTable, load_class_table
from semnav.semantic_map import Segmentation, open_segmentation, read_semantic_ply

from tests.unit.test_bad_input import cli, sample_copy

TABLE = ClassTable(name="test", classes=["floor", "wall", "person"], dynamic=["person"])


class CropSegmenter:
    """A known answer: class `label` inside the centre 472x472 crop, none outside."""

    def __init__(self, label: int = 1, delay_s: float = 0.0, fail: bool = False) -> None:
        self.label, self.delay_s, self.fail = label, delay_s, fail
        self.calls = 0
        self.threads: set[str] = set()

    def segment(self, rgb: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        self.calls += 1
        self.threads.add(threading.current_thread().name)
        time.sleep(self.delay_s)
        if self.fail:
            raise RuntimeError("network exploded")
        h, w = rgb.shape[:2]
        labels = np.full((h, w), 255, np.uint8)
        labels[(h - 472) // 2 : (h + 472) // 2, (w - 472) // 2 : (w + 472) // 2] = self.label
        return labels, np.full((h, w), 0.9, np.float32)


def _run(tmp_path: Path, segmenter, frames: int = 30, scene: str = "indoor", **config):
    source = semnav.open_source(sample_copy(tmp_path / "seq", frames))
    cfg = SystemConfig(deterministic=True)
    for key, value in config.items():
        setattr(cfg.semantics, key, value)
    segmentation = Segmentation(segmenter, TABLE, scene, Path("test.onnx"))
    return run_sequence(source, tmp_path / "out", cfg, segmentation=segmentation)


def test_every_keyframe_is_segmented_off_the_tracking_thread_and_fused(tmp_path: Path):
    segmenter = CropSegmenter(label=1)
    outputs = _run(tmp_path, segmenter, frames=60, min_votes=1)
    sem = outputs.summary["semantics"]
    assert sem["enabled"] and sem["keyframes_dropped"] == 0
    assert sem["keyframes_labelled"] == sem["keyframes_queued"] == outputs.summary["keyframes"]
    assert segmenter.threads == {"semnav-segment"}
    assert sem["labelled_points"] > 100 and sem["points_by_class"] == {
        "wall": sem["labelled_points"]
    }
    ply = read_semantic_ply(outputs.folder / "semantic_points.ply")
    assert ply["label"].size == sem["map_points"]
    assert set(np.unique(ply["label"])) <= {1, 255}
    assert (ply["rgb"][ply["label"] == 1] == TABLE.colour(1)).all()
    assert len(ply["label"]) > 0 and (ply["label"] == 1).sum() == sem["labelled_points"]
    assert sem["lag"]["median_ms"] > 0 and "label_fusion" in outputs.summary["timings"]


def test_points_outside_the_crop_get_no_vote(tmp_path: Path):
    source = semnav.open_source(sample_copy(tmp_path / "seq", 3))
    system = semnav.System(source.camera, SystemConfig(deterministic=True))
    frame = next(iter(source.frames()))
    result = system.track(frame)
    assert result.keyframe_id == 0
    labels = np.full((480, 640), 255, np.uint8)
    labels[:, :320] = 2  # left half only, and confidence high
    assert system.add_labels(0, labels, np.ones((480, 640), np.float32))
    system.config.semantics  # noqa: B018 - defaults: 3 votes needed; one keyframe casts 1
    points = system.map_points()
    assert (points["label"] == 255).all()
    assert not system.add_labels(99, labels)  # no such keyframe
    with pytest.raises(semnav.errors.SourceError, match="uint8"):
        system.add_labels(0, labels.astype(np.int32))


def test_believed_classes_only_and_low_confidence_casts_no_vote(tmp_path: Path):
    # "person" is believed indoors in TABLE, but with min_confidence above the segmenter's
    # 0.9 no pixel votes at all.
    outputs = _run(tmp_path, CropSegmenter(label=2), min_confidence=0.95)
    assert outputs.summary["semantics"]["labelled_points"] == 0


def test_street_classes_are_not_believed_indoors(tmp_path: Path):
    camvid = load_class_table("camvid")
    assert not any(camvid.believed("indoor")) and all(camvid.believed("outdoor"))
    source = semnav.open_source(sample_copy(tmp_path / "seq", 20))
    cfg = SystemConfig(deterministic=True)
    road = CropSegmenter(label=camvid.classes.index("road"))
    seg = Segmentation(road, camvid, "indoor", Path("m.onnx"))
    indoor = run_sequence(source, tmp_path / "in", cfg, segmentation=seg).summary["semantics"]
    assert indoor["labelled_points"] == 0 and indoor["keyframes_labelled"] > 0
    seg = Segmentation(road, camvid, "outdoor", Path("m.onnx"))
    cfg.semantics.min_votes = 1
    outdoor = run_sequence(source, tmp_path / "out", cfg, segmentation=seg).summary["semantics"]
    assert set(outdoor["points_by_class"]) == {"road"}


def test_a_slow_segmenter_drops_the_oldest_keyframes_and_never_blocks_tracking(tmp_path: Path):
    slow = CropSegmenter(delay_s=2.5)  # longer than tracking 100 frames takes
    outputs = _run(tmp_path, slow, frames=100, queue=1)
    sem = outputs.summary["semantics"]
    assert sem["keyframes_dropped"] > 0
    assert (
        sem["keyframes_labelled"] + sem["keyframes_dropped"] + sem["keyframes_gone"]
        == (sem["keyframes_queued"])
    )
    assert outputs.summary["tracked"] == 100


def test_a_failing_segmenter_is_reported_and_slam_goes_on(tmp_path: Path):
    outputs = _run(tmp_path, CropSegmenter(fail=True), frames=80)
    sem = outputs.summary["semantics"]
    assert sem["segmentation_failures"] == 3  # then it stops trying
    assert sem["keyframes_queued"] > 3 and sem["keyframes_labelled"] == 0
    assert "network exploded" in sem["errors"][0]
    assert outputs.summary["tracked"] == 80


def test_wrong_sized_labels_are_a_reported_failure(tmp_path: Path):
    class Tiny(CropSegmenter):
        def segment(self, rgb):
            return np.zeros((10, 10), np.uint8), np.zeros((10, 10), np.float32)

    sem = _run(tmp_path, Tiny()).summary["semantics"]
    assert sem["segmentation_failures"] > 0 and "segmenter returned" in sem["errors"][0]


def test_deterministic_mode_same_labels_same_map(tmp_path: Path):
    first = _run(tmp_path / "a", CropSegmenter(), frames=60, min_votes=1)
    second = _run(tmp_path / "b", CropSegmenter(), frames=60, min_votes=1)
    a = read_semantic_ply(first.folder / "semantic_points.ply")
    b = read_semantic_ply(second.folder / "semantic_points.ply")
    assert np.array_equal(a["label"], b["label"]) and np.array_equal(a["xyz"], b["xyz"])


def test_run_with_the_shipped_model_and_without(tmp_path: Path):
    seq = sample_copy(tmp_path / "seq", 20)
    result = cli("run", seq, "--out", tmp_path / "o", "--scene", "outdoor")
    assert result.exit_code == 0, result.output
    assert "semantics (outdoor, camvid)" in result.output
    report = json.loads((tmp_path / "o" / "report.json").read_text())
    assert report["semantics"]["keyframes_labelled"] >= 1
    assert (tmp_path / "o" / "semantic_points.ply").is_file()
    result = cli("run", seq, "--out", tmp_path / "o2", "--no-segment")
    assert "semantics: segmentation off" in result.output
    assert not (tmp_path / "o2" / "semantic_points.ply").exists()


def test_missing_model_runs_without_labels_and_says_so(tmp_path: Path):
    seq = sample_copy(tmp_path / "seq", 12)
    result = cli("run", seq, "--out", tmp_path / "o", "--seg-model", tmp_path / "none.onnx")
    assert result.exit_code == 0, result.output
    assert "segmentation off" in result.output and "not found" in result.output
    report = json.loads((tmp_path / "o" / "report.json").read_text())
    assert report["semantics"]["enabled"] is False


def test_class_table_that_does_not_match_the_model_is_refused(tmp_path: Path):
    seq = sample_copy(tmp_path / "seq", 12)
    result = cli("run", seq, "--out", tmp_path / "o", "--class-table", "cityscapes")
    assert result.exit_code == 2 and "do not match the class table" in result.output


def test_open_segmentation_refuses_a_model_larger_than_the_camera():
    from semnav.config import CameraConfig, SemanticsSettings

    small = CameraConfig(width=320, height=240, fx=260, fy=260, cx=160, cy=120)
    segmentation, why = open_segmentation(SemanticsSettings(), small)
    assert segmentation is None and "larger than the 320x240 camera" in why


def test_moving_object_excluded_from_tracking_lowers_the_error(tmp_path: Path):
    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
    from dynamic_objects import run, write_sequence

    keys = write_sequence(tmp_path / "seq", 80)
    off = run(tmp_path / "seq", keys, False, tmp_path / "off")
    on = run(tmp_path / "seq", keys, True, tmp_path / "on")
    assert on["semantics"]["points_by_class"].get("pedestrian", 0) > 0
    assert on["evaluation"]["ate_rmse"] < off["evaluation"]["ate_rmse"]


def test_things_the_network_names_become_objects_where_believed(tmp_path: Path):
    # A segmenter that calls everything in the crop a pole: outdoors the labelled points make
    # pole objects in objects.json (source "labels"); indoors a street table names nothing.
    table = ClassTable(
        name="street", classes=["road", "pole"], things=["pole"], scenes={"pole": ["outdoor"]}
    )
    source = semnav.open_source(sample_copy(tmp_path / "seq", 60))
    for scene, expect in (("outdoor", True), ("indoor", False)):
        cfg = SystemConfig(deterministic=True)
        cfg.semantics.min_votes = 1
        seg = Segmentation(CropSegmenter(label=1), table, scene, Path("m.onnx"))
        out = run_sequence(source, tmp_path / scene, cfg, segmentation=seg)
        objects = json.loads((out.folder / "objects.json").read_text())["objects"]
        named = [o for o in objects if o["source"] == "labels"]
        assert bool(named) == expect, scene
        assert all(o["class"] == "pole" and 0 < o["confidence"] <= 1 for o in named)
        assert all(o["points"] >= 5 and o["keyframes_observing"] >= 1 for o in named)
        assert any(o["source"] == "geometry" for o in objects)  # the kitchen's counter etc.
