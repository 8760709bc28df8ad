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


def test_a_floor_too_small_a_share_of_the_walk_is_found_in_its_parts():
    """A walk whose floor is 4 % of the depth (RANSAC over the whole needs 5 %): two parts of
    five clouds see it; a third, where the camera went low over a table top, takes the table
    for its floor (0.95 m below that camera), and the table holds more points than the floor.
    The floor is the plane most parts found."""
    from semnav.navigation import fit_floor

    rng = np.random.default_rng(3)

    def patch(n: int, z: float) -> np.ndarray:
        return np.column_stack(
            [rng.uniform(0.3, 2.0, n), rng.uniform(-1, 1, n), z + rng.normal(0, 0.005, n)]
        )

    def wall(n: int, x: float) -> np.ndarray:
        return np.column_stack(
            [x + rng.normal(0, 0.005, n), rng.uniform(-3, 3, n), rng.uniform(0.3, 2.5, n)]
        )

    first = np.eye(4)
    first[:3, :3] = np.array([[0, 0, 1.0], [-1, 0, 0], [0, -1, 0]])  # looking along +x, image up +z
    first[:3, 3] = [0, 0, 1.4]
    scans = []
    for k in range(15):
        points = wall(12_000, 3.0 + 0.3 * k)
        camera = np.array([0.0, 0.0, 1.4])
        if k in (0, 5):
            points = np.vstack([points, patch(4_000, 0.0)])
        if k == 10:
            points, camera = np.vstack([points, patch(10_000, 0.55)]), np.array([0.0, 0.0, 1.5])
        scans.append((camera, points))
    points = np.concatenate([p for _, p in scans])
    assert fit_floor(points, first) is None  # the whole alone: no floor
    normal, d = fit_floor(points, first, scans)
    assert normal[2] > 0.999 and abs(d) < 0.01, (normal, d)
    # Where the whole cloud finds it, that is the answer, parts or not.
    floor_only = np.vstack([patch(5_000, 0.0), wall(5_000, 3.0)])
    normal, d = fit_floor(floor_only, first, [(first[:3, 3], floor_only)] * 6)
    assert normal[2] > 0.999 and abs(d) < 0.01


def test_the_live_map_takes_back_frame_clouds_dropped_beyond_the_cap():
    """A long walk on a loaded map drops its oldest frame clouds (the cap): the live map takes
    them back out, and goes on updating."""
    from navigation_room import camera_pose, render

    from semnav.navigation import KeyframeClouds, LiveNavigation

    rendered, _, _ = _rendered_keyframes(1)
    clouds = KeyframeClouds(rendered.camera, max_frames=3)
    live = LiveNavigation(clouds, refit_every=100)
    for i in range(6):
        R, t = camera_pose(i, 6)
        depth, _ = render(R, t, 1)
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = R, t
        clouds.add(float(i), np.where(np.isfinite(depth), depth, 0.0), 6.0, T_w_c=T)
        scene = live.update(*clouds.with_frames(np.zeros(0), np.zeros((0, 4, 4))))
        assert scene is not None, i
    assert live.counts["integrated"] == 6 and live.counts["removed"] == 3
    assert scene["keyframes"] == 0 and scene["frames"] == 3


def test_one_part_alone_is_not_believed_to_be_the_floor():
    """The parts' fallback needs two parts to agree: a walk where only one part finds a plane
    in a floor's band (a table top under a camera held low) has no floor, as the whole-cloud
    fit says when nothing is where a floor must be."""
    from semnav.navigation import fit_floor

    rng = np.random.default_rng(4)
    first = np.eye(4)
    first[:3, :3] = np.array([[0, 0, 1.0], [-1, 0, 0], [0, -1, 0]])
    first[:3, 3] = [0, 0, 1.4]
    scans = []
    for k in range(12):
        wall = np.column_stack(
            [3.0 + 0.3 * k + rng.normal(0, 0.005, 12_000), rng.uniform(-3, 3, 12_000),
             rng.uniform(0.3, 2.5, 12_000)]
        )  # fmt: skip
        camera = np.array([0.0, 0.0, 1.4])
        if k == 5:  # the table 0.95 m under this camera only
            table = np.column_stack(
                [rng.uniform(0.3, 2.0, 10_000), rng.uniform(-1, 1, 10_000),
                 0.6 + rng.normal(0, 0.005, 10_000)]
            )  # fmt: skip
            wall, camera = np.vstack([wall, table]), np.array([0.0, 0.0, 1.55])
        scans.append((camera, wall))
    points = np.concatenate([p for _, p in scans])
    assert fit_floor(points, first, scans) is None


def test_depth_clouds_saved_beside_a_map_come_back_equal_and_damage_is_named(tmp_path: Path):
    """The clouds of the keyframes still in the map and the kept frames' (with their poses) are
    written beside a saved map and read back equal; a damaged, foreign or other-camera file is
    refused with a ValueError that names it (200 mutated files: nothing else is raised)."""
    from semnav.navigation import KeyframeClouds

    rendered, stamps, poses = _rendered_keyframes(4)
    clouds = KeyframeClouds(rendered.camera)
    clouds.clouds.update(rendered.clouds)
    clouds.add(
        9.0, np.full((rendered.camera.height, rendered.camera.width), 2.0), 6.0, T_w_c=poses[1]
    )
    path = tmp_path / "walk.map.depth.npz"
    key = [4, 1000, 123456]  # the map file's keyframes, points, bytes
    written = clouds.save(path, stamps[:3], key)  # keyframe 3 was culled: not saved
    assert written == {"keyframes": 3, "frames": 1, "bytes": path.stat().st_size}
    keyframes = dict(zip(stamps[:3].tolist(), poses[:3]))  # the loaded map's
    back = KeyframeClouds(rendered.camera)
    assert back.load(path, key, keyframes) == {"keyframes": 3, "frames": 1}
    assert sorted(back.clouds) == [0.0, 1.0, 2.0, 9.0]
    for t in back.clouds:
        assert np.array_equal(back.clouds[t], clouds.clouds[t])
    assert np.array_equal(back.frame_poses[9.0], poses[1])
    # Another save of the map (written between the map and this file, or without it): its
    # keyframes' clouds still serve, by stamp, those the map still has; the frames' do not.
    older = KeyframeClouds(rendered.camera)
    counts = older.load(path, [4, 1000, 123457], dict(list(keyframes.items())[:2]))
    assert counts["keyframes"] == 2 and counts["frames"] == 0 and "another save" in counts["note"]
    assert sorted(older.clouds) == [0.0, 1.0] and not older.frame_poses
    other = rendered.camera.model_copy(update={"fx": rendered.camera.fx + 1})
    with pytest.raises(ValueError, match="another camera"):
        KeyframeClouds(other).load(path, key, keyframes)
    raw = path.read_bytes()
    rng = np.random.default_rng(1)
    for k in range(200):
        damaged = bytearray(raw[: rng.integers(0, len(raw))] if k % 2 else raw)
        for _ in range(1 + k % 5):
            if damaged:
                damaged[rng.integers(0, len(damaged))] = rng.integers(0, 256)
        path.write_bytes(bytes(damaged))
        try:
            KeyframeClouds(rendered.camera).load(path, key, keyframes)
        except ValueError as error:
            assert str(path) in str(error)


def test_this_walk_s_view_replaces_the_cloud_loaded_with_the_map(tmp_path: Path):
    """What changed since the map's walks shows: a cloud loaded with the map does not keep this
    walk from keeping its own of the same view, and goes when it does (a moved chair is seen
    where it is now, not also where it was)."""
    from semnav.navigation import KeyframeClouds

    rendered, stamps, poses = _rendered_keyframes(3)
    saved = KeyframeClouds(rendered.camera)
    saved.clouds.update(rendered.clouds)
    file = tmp_path / "m.depth.npz"
    saved.save(file, stamps, [3, 1, 1])
    walk = KeyframeClouds(rendered.camera)
    walk.load(file, [3, 1, 1], dict(zip(stamps.tolist(), poses)))
    assert sorted(walk.clouds) == [0.0, 1.0, 2.0]
    assert not walk.covers(poses[1])  # loaded views do not count
    depth = np.full((rendered.camera.height, rendered.camera.width), 1.5)
    walk.add(50.0, depth, 6.0, T_w_c=poses[1])  # this walk looks where keyframe 1 did
    assert sorted(walk.clouds) == [0.0, 2.0, 50.0] and walk.covers(poses[1])
    walk.seen_from(poses[2])  # and makes a keyframe where keyframe 2 was
    assert sorted(walk.clouds) == [0.0, 50.0]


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
    assert (
        report["octree"]["insert_ms_per_cloud"]["count"] == report["keyframes"] + report["frames"]
    )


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


def _rendered_keyframes(frames: int = 12):
    """KeyframeClouds of the rendered room and the true keyframe poses (T_w_c)."""
    from navigation_room import FOCAL, HEIGHT, WIDTH, camera_pose, render

    from semnav.config import CameraConfig
    from semnav.navigation import KeyframeClouds

    camera = CameraConfig(
        width=WIDTH, height=HEIGHT, fx=FOCAL, fy=FOCAL, cx=WIDTH / 2 - 0.5, cy=HEIGHT / 2 - 0.5
    )
    clouds = KeyframeClouds(camera)
    stamps, poses = [], []
    for i in range(frames):
        R, t = camera_pose(i, frames)
        depth, _ = render(R, t, 1)
        clouds.add(float(i), np.where(np.isfinite(depth), depth, 0.0), 6.0)
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = R, t
        stamps.append(float(i))
        poses.append(T)
    return clouds, np.array(stamps), np.array(poses)


def _nudged(T: np.ndarray, dx: float) -> np.ndarray:
    out = T.copy()
    out[0, 3] += dx
    return out


def test_frame_clouds_are_kept_one_per_new_viewpoint_and_placed_at_their_poses():
    """Walking a loaded map makes few or no keyframes: a frame's cloud is kept when no kept
    frame or keyframe view is within 0.1 m and 10 degrees, at the pose it was tracked at, the
    oldest dropped beyond the cap; placed after the keyframes, a kept frame's pose wins over a
    keyframe's of its stamp."""
    from semnav.navigation import FRAME_SPACING_M, KeyframeClouds, placed

    rendered, _, poses = _rendered_keyframes(4)
    clouds = KeyframeClouds(rendered.camera, max_frames=3)
    depth = np.full((8, 8), 2.0)
    assert not clouds.covers(poses[0])
    clouds.add(0.0, depth, 6.0, T_w_c=poses[0])
    assert clouds.covers(poses[0]) and clouds.covers(_nudged(poses[0], 0.9 * FRAME_SPACING_M))
    assert not clouds.covers(_nudged(poses[0], 1.1 * FRAME_SPACING_M))
    turned = poses[0].copy()
    c, s_ = np.cos(np.radians(11)), np.sin(np.radians(11))
    turned[:3, :3] = poses[0][:3, :3] @ np.array([[c, 0, s_], [0, 1, 0], [-s_, 0, c]])
    assert not clouds.covers(turned)  # 11 degrees: a new viewpoint
    clouds.seen_from(turned)  # a keyframe's cloud was taken there
    assert clouds.covers(turned) and len(clouds.frame_poses) == 1
    for k in range(1, 4):
        clouds.add(float(k), depth, 6.0, T_w_c=poses[k])
    assert sorted(clouds.frame_poses) == sorted(clouds.clouds) == [1.0, 2.0, 3.0]
    keyframe_stamps, keyframe_poses = np.array([2.0, 9.0]), np.stack([np.eye(4)] * 2)
    all_stamps, all_poses = clouds.with_frames(keyframe_stamps, keyframe_poses)
    assert all_stamps.tolist() == [2.0, 9.0, 1.0, 2.0, 3.0] and all_poses.shape == (5, 4, 4)
    scans = clouds.place(all_stamps, all_poses)
    assert len(scans) == 3  # keyframe 9 has no cloud; stamp 2 is placed once, at the frame's pose
    origins = np.array([origin for origin, _ in scans])
    k = int(np.argmin(np.linalg.norm(origins - poses[2][:3, 3], axis=1)))
    assert np.allclose(scans[k][0], poses[2][:3, 3])
    assert np.allclose(scans[k][1], placed(clouds.points_c(2.0), poses[2]))
    empty = KeyframeClouds(rendered.camera)
    assert empty.with_frames(keyframe_stamps, keyframe_poses)[0] is keyframe_stamps


def test_frame_clouds_move_with_their_keyframes_through_a_loop_correction(tmp_path: Path):
    """A frame's cloud is anchored to a keyframe of its map: when loop closing or a merge moves
    the keyframes, it moves with them (as keyframes' clouds do); a culled anchor hands it on
    where it lay; one in another map of the atlas leaves it out, and out of the saved file."""
    from semnav.navigation import KeyframeClouds

    rendered, _, poses = _rendered_keyframes(3)
    clouds = KeyframeClouds(rendered.camera)
    depth = np.full((rendered.camera.height, rendered.camera.width), 2.0)
    kf_stamps = np.array([10.0, 11.0])
    kf_poses = np.stack([poses[0], _nudged(poses[0], 1.0)])
    frame = _nudged(poses[0], 0.3)
    clouds.add(1.0, depth, 6.0, T_w_c=frame, anchor=(10.0, kf_poses[0]))
    _, placed_poses = clouds.with_frames(kf_stamps, kf_poses)
    assert np.allclose(placed_poses[-1], frame)  # nothing moved yet
    # A loop correction turns keyframe 10 by 5 degrees about its camera and shifts it 20 cm:
    # the frame keeps its place relative to it.
    c, s_ = np.cos(np.radians(5)), np.sin(np.radians(5))
    correction = np.eye(4)
    correction[:3, :3] = [[c, -s_, 0], [s_, c, 0], [0, 0, 1]]
    correction[:3, 3] = [0.2, 0.0, 0.0]
    corrected = kf_poses.copy()
    corrected[0] = correction @ kf_poses[0]
    _, placed_poses = clouds.with_frames(kf_stamps, corrected)
    assert np.allclose(placed_poses[-1], correction @ frame)
    # Keyframe 10 culled: keyframe 11 (the nearest left) takes the cloud where it lay.
    _, placed_poses = clouds.with_frames(kf_stamps[1:], corrected[1:])
    assert np.allclose(placed_poses[-1], correction @ frame)
    moved = corrected[1:].copy()
    moved[0][:3, 3] += [0.0, 0.1, 0.0]
    _, placed_poses = clouds.with_frames(kf_stamps[1:], moved)
    assert np.allclose(placed_poses[-1][:3, 3], (correction @ frame)[:3, 3] + [0.0, 0.1, 0.0])
    # Its anchor now in another map of the atlas (the main map changed): left out, and not saved.
    stamps, placed_poses = clouds.with_frames(np.array([20.0]), poses[2:3], elsewhere={11.0})
    assert stamps.tolist() == [20.0] and len(placed_poses) == 1
    assert clouds.save(tmp_path / "d.npz", np.array([20.0]), [1, 2, 3])["frames"] == 0
    assert not clouds.covers(clouds.frame_poses[1.0])  # its pose is another map's now
    stamps, _ = clouds.with_frames(kf_stamps[1:], moved)  # main again: back in
    assert stamps.tolist() == [11.0, 1.0]
    # Saved with its anchor: loaded into an atlas where keyframe 11 is in another map than the
    # main one, it stays out, though another map's keyframe 20 lies nearer its pose.
    key = [1, 2, 3]
    assert clouds.save(tmp_path / "d.npz", np.array([11.0]), key)["frames"] == 1
    back = KeyframeClouds(rendered.camera)
    near = clouds.frame_poses[1.0].copy()
    back.load(tmp_path / "d.npz", key, {11.0: moved[0], 20.0: near})
    assert back.with_frames(np.array([20.0]), near[None], elsewhere={11.0})[0].tolist() == [20.0]
    assert back.with_frames(kf_stamps[1:], moved)[0].tolist() == [11.0, 1.0]
    # Away, and then its anchor gone from every map: dropped, not placed in the wrong map.
    back.with_frames(np.array([20.0]), near[None], elsewhere={11.0})
    assert back.with_frames(np.array([20.0]), near[None])[0].tolist() == [20.0]
    assert 1.0 not in back.frame_poses and 1.0 not in back.clouds


def test_live_map_integrates_only_what_changed_and_equals_a_rebuild():
    from semnav import _core
    from semnav.navigation import LiveNavigation, placed

    clouds, stamps, poses = _rendered_keyframes()
    live = LiveNavigation(clouds, move_m=0.02, refit_every=100)
    scene = live.update(stamps[:8], poses[:8])
    assert scene is not None and live.counts["integrated"] == 8 and scene["keyframes"] == 8
    # Bundle adjustment moved keyframe 2 by 5 cm and keyframe 3 by 1 cm; keyframe 5 was
    # culled; four keyframes are new.
    moved = poses.copy()
    moved[2], moved[3] = _nudged(poses[2], 0.05), _nudged(poses[3], 0.01)
    keep = np.array([k for k in range(len(stamps)) if k != 5])
    scene = live.update(stamps[keep], moved[keep])
    assert live.counts == {
        "integrated": 12,
        "reintegrated": 1,  # keyframe 2 only: 1 cm is within the 2 cm threshold
        "removed": 1,
        "floor_refits": 0,  # fitted once; refined every 100 keyframes
        "rebuilds": 1,
    }
    # The same as integrating every kept keyframe from scratch at the pose it stands at
    # (keyframe 3 at its old pose, the one it was integrated at).
    stand = moved.copy()
    stand[3] = poses[3]
    fresh = _core.NavigationMap(list(live.floor[0]), live.floor[1])
    for k in keep:
        fresh.integrate(placed(clouds.points_c(float(k)), stand[k]))
    a, b = live.map.voxels(), fresh.voxels()
    assert live.map.occupied == fresh.occupied
    assert np.array_equal(a["xyz"], b["xyz"]) and np.array_equal(a["cls"], b["cls"])
    assert [o["kind"] for o in scene["objects"]] == [o["kind"] for o in fresh.objects()]


def test_floor_refinement_converges_and_does_not_jump():
    from semnav.navigation import refine_plane

    rng = np.random.default_rng(4)
    floor = np.column_stack([rng.uniform(-3, 3, (20000, 2)), rng.normal(0, 0.005, 20000)])
    counter = np.column_stack([rng.uniform(0, 1, (5000, 2)), np.full(5000, 0.9)])
    points = np.concatenate([floor, counter])
    start = np.array([np.sin(np.radians(0.3)), 0, np.cos(np.radians(0.3))])  # 0.3 deg off
    normal, d = refine_plane(points, start, 0.01)
    assert np.degrees(np.arccos(normal[2])) < 0.05 and abs(d) < 0.002
    assert refine_plane(points[:100], start, 0.01) is None  # too few points on it


def test_keyframe_clouds_are_compact_and_unproject_back():
    clouds, _, _ = _rendered_keyframes(2)
    mm = clouds.clouds[0.0]
    assert mm.dtype == np.uint16 and mm.shape == (120, 160)
    points = clouds.points_c(0.0)
    assert len(points) == int((mm > 0).sum()) and np.all(points[:, 2] > 0)
    # A pixel's depth comes back to the millimetre.
    assert np.allclose(np.sort(points[:, 2])[:3] * 1000, np.sort(mm[mm > 0])[:3])


def test_learned_objects_only_for_believed_things():
    from semnav.segmentation.classes import load_class_table
    from semnav.semantic_map import labelled_objects

    table = load_class_table("camvid")
    pole, road = table.classes.index("pole"), table.classes.index("road")
    rng = np.random.default_rng(1)
    n = 80
    xyz = np.concatenate([
        np.column_stack([3 + 0.05 * rng.random(n), 1 + 0.05 * rng.random(n), 3 * rng.random(n)]),
        np.column_stack([10 * rng.random(n), 10 * rng.random(n), np.zeros(n)]),
    ])  # fmt: skip
    points = {
        "xyz": xyz,
        "label": np.array([pole] * n + [road] * n, np.uint8),
        "share": np.full(2 * n, 0.9, np.float32),
        "observations": np.full(2 * n, 5, np.int32),
    }
    up = np.array([0, 0, 1.0])
    outdoors = labelled_objects(points, table, "outdoor", up, 0.0)
    assert [o["kind"] for o in outdoors] == ["pole"]  # road is stuff, not an object
    o = outdoors[0]
    assert o["source"] == "labels" and o["points"] == n and o["confidence"] == pytest.approx(0.9)
    assert o["bottom"] == pytest.approx(0.0, abs=0.1) and o["top"] == pytest.approx(3.0, abs=0.1)
    assert labelled_objects(points, table, "indoor", up, 0.0) == []  # a kitchen has no poles
    # People move: their points make no object (one gone by would be announced); and the
    # points of another atlas map are in another frame.
    walker = {
        **points,
        "label": np.where(points["label"] == pole, table.classes.index("pedestrian"), road).astype(
            np.uint8
        ),
    }
    assert labelled_objects(walker, table, "outdoor", up, 0.0) == []
    two_maps = {**points, "map_id": np.array([1] * n + [0] * n, np.uint32)}
    assert labelled_objects(two_maps, table, "outdoor", up, 0.0, map_id=0) == []
    assert len(labelled_objects(two_maps, table, "outdoor", up, 0.0, map_id=1)) == 1


def test_the_scene_is_kept_live_during_the_run(tmp_path: Path):
    seq = sample_copy(tmp_path / "seq", 100)
    result = cli("run", seq, "--out", tmp_path / "o", "--no-segment", "--realtime")
    assert result.exit_code == 0, result.output
    report = json.loads((tmp_path / "o" / "report.json").read_text())["navigation"]
    live = report["live"]
    assert live["enabled"] and live["updates"] >= 1 and live["integrated"] >= 1
    assert live["update_ms"]["count"] == live["updates"]
    objects = json.loads((tmp_path / "o" / "objects.json").read_text())
    assert objects["live"] is False  # the final map replaced the live one
    assert max(o["observations"] for o in objects["objects"]) >= 2  # seen before the end


def test_objects_json_is_written_while_the_run_goes_on(tmp_path: Path):
    import time

    from semnav.navigation import SceneWorker

    clouds, stamps, poses = _rendered_keyframes(6)
    worker = SceneWorker(clouds, lambda: (stamps, poses), min_interval_s=0.0, folder=tmp_path)
    worker.keyframe_added()
    deadline = time.monotonic() + 20
    while worker.latest() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    worker.close()
    assert not worker._thread.is_alive()
    written = json.loads((tmp_path / "objects.json").read_text())
    assert written["live"] is True and written["keyframes"] == 6
    assert {"table-height surface", "seat"} <= {o["class"] for o in written["objects"]}


def test_depth_in_the_wrong_units_is_named_against_a_map_and_by_the_floor_it_hides():
    from semnav.navigation import floor_at_other_scale, suggested_depth_scale
    from semnav.pipeline import depth_against_map

    assert depth_against_map(1.7, [1.5, 1.9, 2.2], 5000) is None  # another view, same units
    assert depth_against_map(1.8, [0.85] * 30, 5000) is None  # facing a wall: 0.47 times
    assert depth_against_map(None, [1.5], 5000) is None and depth_against_map(1.7, [], 5000) is None
    note = depth_against_map(1.7, [8.4, 8.6, 8.5], 1000)
    assert note is not None and "(5 times farther)" in note and "this run's 1000 units" in note
    assert "depth_scale 5000 would match the map" in note
    note = depth_against_map(1.7, [0.34], 25000)
    assert "(5 times nearer)" in note and "depth_scale 5000 would" in note
    # No floor where a worn camera's is (0.9-2.2 m below): one 5 times nearer, as a TUM file
    # read with 25000 units per metre puts it, is named with the scale that would find it.
    rng = np.random.default_rng(2)
    first = np.eye(4)
    first[:3, :3] = np.array([[0, 0, 1.0], [-1, 0, 0], [0, -1, 0]])  # looking along x, z up
    first[:3, 3] = [0.0, 0.0, 1.4]
    floor = np.column_stack([rng.uniform(0.5, 4, 20_000), rng.uniform(-2, 2, 20_000),
                             rng.normal(0, 0.003, 20_000)])  # fmt: skip
    wall = np.column_stack(
        [np.full(5_000, 4.0), rng.uniform(-2, 2, 5_000), rng.uniform(0, 2.5, 5_000)]
    )
    shrunk, shrunk_pose = np.vstack([floor, wall]) * 0.2, first.copy()
    shrunk_pose[:3, 3] *= 0.2
    note = floor_at_other_scale(shrunk, shrunk_pose, 25000.0)
    assert note is not None and "5 times farther" in note and "1.40 m below" in note, note
    assert "its depth_scale is likely 5000 (this run's 25000)" in note
    assert floor_at_other_scale(wall, first, 5000.0) is None  # no plane at any usual scale
    assert suggested_depth_scale(5400.0) == "5000" and suggested_depth_scale(4700.0) == "5000"
    assert suggested_depth_scale(2500.0) is None  # no usual unit near: the factor alone


def test_a_frame_outside_the_main_map_keeps_no_cloud_and_one_inside_is_anchored_nearest():
    from types import SimpleNamespace

    from semnav.pipeline import _frame_anchor

    poses = np.stack([np.eye(4)] * 3)
    poses[:, 0, 3] = [0.0, 1.0, 2.0]

    class Atlas:  # the two calls _frame_anchor makes of a System
        def main_map(self) -> int:
            return 0

        def keyframe_trajectory(self, map_id=None):
            return np.array([5.0, 6.0, 7.0]), poses

    T = np.eye(4)
    T[0, 3] = 1.2
    stamp, T_w_kf = _frame_anchor(Atlas(), SimpleNamespace(map_id=0, T_w_c=T))
    assert stamp == 6.0 and np.allclose(T_w_kf, poses[1])
    assert _frame_anchor(Atlas(), SimpleNamespace(map_id=1, T_w_c=T)) is None  # a new map's
