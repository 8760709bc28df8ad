"""Navigation classes and objects from depth, on the rendered room with known geometry
(benchmarks/navigation_room.py) and on the shipped sample."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
from navigation_room import OBJECTS, STAIRS, evaluate, evaluate_stairs  # noqa: E402

from tests.unit.test_bad_input import cli, sample_copy  # noqa: E402


@pytest.fixture(scope="module")
def room() -> dict:
    return evaluate(frames=40, step=4)


def test_floor_is_found_from_a_tilted_prior(room):
    assert room["floor_tilt_deg"] < 2.0
    assert room["floor_height_error"] < 0.02


@pytest.mark.parametrize("name", ["floor", "wall", "obstacle", "overhang", "drop-off"])
def test_each_navigation_class_is_mostly_right(room, name):
    accuracy, voxels = room["per_class"][name]
    assert voxels > 50 and accuracy >= 0.9, (name, accuracy)


@pytest.mark.parametrize("kind", sorted(OBJECTS))
def test_every_object_is_found_near_its_true_centre(room, kind):
    assert room["objects"][kind] is not None and room["objects"][kind] < 0.10, kind


def test_the_step_down_is_found_beyond_its_edge(room):
    # The lower floor right behind the edge is hidden from a camera above it.
    assert room["drop_edge_x"] is not None and 3.95 < room["drop_edge_x"] < 4.5


@pytest.mark.parametrize("name", ["floor", "wall", "obstacle", "overhang", "drop-off"])
def test_octree_voxels_are_occupied_and_labelled(room, name):
    # A 10 cm shelf seen from below at grazing angles loses some voxels to rays passing its
    # edges (86 % occupied with these 40 frames, 92 % with the benchmark's 80).
    voxels, occupied, right = room["octree"]["per_class"][name]
    assert voxels > 50 and occupied >= 0.85 and right >= 0.9, (name, occupied, right)
    assert room["octree"]["occupied_leaves"] == room["octree"]["occupied"]  # nothing made up


def test_stairs_are_stairs_with_their_risers_not_seats_and_tables():
    stairs = evaluate_stairs(frames=40)
    for kind, (_, risers) in STAIRS.items():
        found = stairs["stairs"][kind]
        assert found is not None, kind
        assert found["steps"] == risers and found["error"] < 0.10, (kind, found)
    assert not {"seat", "table-height surface", "step up"} & set(stairs["other_objects"])


def test_no_floor_no_navigation_map():
    from semnav import _core

    wall = np.column_stack([np.zeros(500), np.random.default_rng(0).random((500, 2))])
    assert _core.fit_floor(wall, [0, 0, 1.0], [1.0, 0.5, 0.5]) is None


def test_bad_navigation_config_is_refused():
    from semnav import _core

    config = _core.NavigationConfig()
    config.overhang_min = 3.0  # above the body height
    with pytest.raises(ValueError, match="navigation heights"):
        _core.NavigationMap([0, 0, 1.0], 0.0, config)


def test_run_writes_objects_and_the_top_view(tmp_path: Path):
    seq = sample_copy(tmp_path / "seq", 60)
    result = cli("run", seq, "--out", tmp_path / "o", "--no-segment")
    assert result.exit_code == 0, result.output
    assert "navigation: floor" in result.output
    objects = json.loads((tmp_path / "o" / "objects.json").read_text())
    assert 1.0 < objects["floor"]["camera_height"] < 1.8  # a hand-held camera over the kitchen
    assert objects["objects"] and all(o["source"] == "geometry" for o in objects["objects"])
    assert any(o["class"] == "table-height surface" for o in objects["objects"])  # the counter
    assert (tmp_path / "o" / "semantic_top_view.png").stat().st_size > 10_000
    assert (tmp_path / "o" / "navigation_voxels.ply").is_file()
    octree = (tmp_path / "o" / "octomap.ot").read_bytes()
    assert octree.startswith(b"# Octomap OcTree file") and b"id ColorOcTree" in octree[:400]
    report = json.loads((tmp_path / "o" / "report.json").read_text())["navigation"]
    assert report["octree"]["occupied_voxels"] > 1000
    assert report["octree"]["insert_ms_per_keyframe"]["count"] == report["keyframes"]


def test_rerun_recording_holds_the_run(tmp_path: Path):
    import subprocess

    pytest.importorskip("rerun")
    seq = sample_copy(tmp_path / "seq", 40)
    rrd = tmp_path / "run.rrd"
    result = cli("run", seq, "--out", tmp_path / "o", "--rerun-save", rrd, "--scene", "outdoor")
    assert result.exit_code == 0, result.output
    tool = Path(sys.executable).parent / "rerun"
    verify = subprocess.run([tool, "rrd", "verify", rrd], capture_output=True, text=True)
    assert verify.returncode == 0, verify.stderr
    printed = subprocess.run([tool, "rrd", "print", rrd], capture_output=True, text=True).stdout
    for entity in ("world/camera/image/rgb", "world/camera/image/labels", "world/map_points",
                   "world/voxels", "world/objects", "world/trajectory"):  # fmt: skip
        assert entity in printed, entity
    assert_bad = cli("run", seq, "--out", tmp_path / "o2", "--rerun-save", tmp_path / "x.txt")
    assert assert_bad.exit_code == 2 and ".rrd" in assert_bad.output


def test_visible_objects_have_bearing_and_distance_nearest_first():
    from semnav.config import CameraConfig
    from semnav.navigation import visible_objects

    camera = CameraConfig(width=640, height=480, fx=500, fy=500, cx=320, cy=240)
    # World z up; the camera 1.3 m high looks along +x (camera z), image right is -y.
    R = np.array([[0, 0, 1.0], [-1.0, 0, 0], [0, -1.0, 0]])
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, [0, 0, 1.3]
    objects = [
        {"kind": "chair", "centroid": [2.0, 1.0, 0.45]},  # ahead, to the left
        {"kind": "table", "centroid": [1.5, -0.3, 0.75]},  # nearer, slightly right
        {"kind": "behind", "centroid": [-2.0, 0.0, 0.5]},
    ]
    seen = visible_objects(objects, T, camera, np.array([0, 0, 1.0]))
    assert [o["kind"] for o in seen] == ["table", "chair"]
    assert seen[0]["distance"] == pytest.approx(np.hypot(1.5, 0.3))
    assert seen[0]["bearing_deg"] == pytest.approx(np.degrees(np.arctan2(0.3, 1.5)))  # right
    assert seen[1]["bearing_deg"] == pytest.approx(-np.degrees(np.arctan2(1.0, 2.0)))  # left


def test_objects_keep_their_ids_across_rebuilds():
    from semnav.navigation import ObjectTracks

    tracks = ObjectTracks()
    first = tracks.update(
        [{"kind": "seat", "centroid": [1, 0, 0.45]}, {"kind": "obstacle", "centroid": [0, 2, 0.2]}],
        1.0,
    )
    second = tracks.update(
        [{"kind": "seat", "centroid": [1.1, 0, 0.45]}, {"kind": "doorway", "centroid": [3, 0, 1]}],
        2.0,
    )
    assert second[0]["track_id"] == first[0]["track_id"]
    assert second[0]["observations"] == 2 and second[0]["first_seen"] == 1.0
    assert second[1]["track_id"] not in {o["track_id"] for o in first}
    third = tracks.update([{"kind": "obstacle", "centroid": [0.05, 2, 0.2]}], 3.0)
    assert third[0]["track_id"] == first[1]["track_id"]  # out of view for a while, not gone


def test_the_scene_is_rebuilt_during_the_run(tmp_path: Path):
    seq = sample_copy(tmp_path / "seq", 100)
    cfg = tmp_path / "c.yaml"
    cfg.write_text("semantics:\n  navigation_rebuild_s: 1.0\n")
    result = cli("run", seq, "--out", tmp_path / "o", "--no-segment", "--realtime", "--config", cfg)
    assert result.exit_code == 0, result.output
    report = json.loads((tmp_path / "o" / "report.json").read_text())["navigation"]
    assert report["online_rebuilds"] >= 1
    objects = json.loads((tmp_path / "o" / "objects.json").read_text())["objects"]
    assert max(o["observations"] for o in objects) >= 2  # seen before the end of the run
