"""Tracking by depth where colour fails: the lights go off, an active depth camera still sees."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import semnav
from semnav.config import SystemConfig

from tests.conftest import SAMPLE

DARK = range(60, 110)  # of the sample's 150 frames (1.7 s with black colour)


def _run(
    depth_tracking_max_s: float, deterministic: bool = False
) -> tuple[list, list[np.ndarray | None], dict]:
    source = semnav.open_source(SAMPLE)
    config = SystemConfig()
    config.semantics.segment = False
    config.deterministic = deterministic
    config.tracking.depth_tracking_max_s = depth_tracking_max_s
    system = semnav.System(source.camera, config)
    results, poses = [], []
    for i, frame in enumerate(source.frames()):
        if i in DARK:
            frame = replace(frame, rgb=np.zeros_like(frame.rgb))
        result = system.track(frame)
        results.append(result)
        poses.append(result.T_w_c if result.state == "ok" else None)
    system.finish()
    return results, poses, system.stats()


def _lit_poses(deterministic: bool = False) -> list[np.ndarray]:
    source = semnav.open_source(SAMPLE)
    config = SystemConfig()
    config.semantics.segment = False
    config.deterministic = deterministic
    system = semnav.System(source.camera, config)
    return [system.track(frame).T_w_c for frame in source.frames()]


def _assert_the_dark_frames_are_posed_by_depth(results: list, stats: dict) -> None:
    assert all(r.state == "ok" for r in results)
    assert [i for i, r in enumerate(results) if r.by_depth] == list(DARK)
    assert stats["tracked_by_depth"] == len(DARK)
    assert stats["maps_created"] == 1
    assert all(r.inliers == 0 and not r.new_keyframe for r in results[DARK.start : DARK.stop])
    # Colour back: features found again at once (relocalised in the same map).
    assert not results[DARK.stop].by_depth and results[DARK.stop].inliers >= 50


def test_frames_in_the_dark_are_posed_by_depth_while_the_mapper_runs_beside_tracking():
    results, _, stats = _run(10.0)
    _assert_the_dark_frames_are_posed_by_depth(results, stats)


def test_frames_in_the_dark_are_posed_by_depth_and_agree_with_the_lit_run():
    # Deterministic, both runs: with the mapper in its own thread the lit run and the dark run's
    # keyframes depend on its timing, and the distance between them spread 3.5-5.0 cm (CI).
    results, poses, stats = _run(10.0, deterministic=True)
    _assert_the_dark_frames_are_posed_by_depth(results, stats)
    # The lit run is colour's estimate; 7-Scenes' depth turns ~9 % more than its colour images
    # do (benchmarks/results/seven_scenes_depth_odometry.md; here 13.99 vs 12.85 degrees over
    # the dark frames), so depth alone ends 3.3 cm from it after 1.7 s.
    lit = _lit_poses(deterministic=True)
    off = [np.linalg.norm(poses[i][:3, 3] - lit[i][:3, 3]) for i in DARK]
    assert max(off) < 0.04, f"dark frames up to {100 * max(off):.1f} cm from the lit run"


def test_without_depth_tracking_the_dark_frames_are_lost():
    results, _, stats = _run(0.0)
    assert [r.state for r in results[DARK.start : DARK.stop]] == ["lost"] * len(DARK)
    assert stats["tracked_by_depth"] == 0
    assert "no features" in results[DARK.start].reason or "inliers" in results[DARK.start].reason


def test_depth_tracking_stops_after_its_time_limit_away_from_the_keyframes():
    # Deterministic: which frames align to a keyframe's depth depends on the mapper's timing.
    results, _, stats = _run(0.45, deterministic=True)
    stamps = [frame.timestamp for frame in semnav.open_source(SAMPLE).frames()]
    by_depth = [i for i, r in enumerate(results) if r.by_depth]
    tied = [i for i, r in enumerate(results) if r.depth_on_keyframe]
    lost = next(i for i, r in enumerate(results) if r.state == "lost")
    assert by_depth == list(range(DARK.start, lost)) and lost in DARK
    # The sample's dark frames look at what its keyframes saw: the first few align to one.
    assert (
        tied and tied[0] < DARK.start + 10 and stats["tracked_by_depth_on_keyframes"] == len(tied)
    )
    # Then the view moves on, the frames align to each other (drift grows), and 0.45 s after
    # the last one tied to a keyframe tracking is lost.
    assert stamps[lost - 1] - stamps[tied[-1]] <= 0.45 < stamps[lost] - stamps[tied[-1]]
    assert "depth_tracking_max_s" in results[lost].reason


def test_the_shipped_lights_off_sample_is_the_sample_with_black_colour():
    lit = semnav.open_source(SAMPLE)
    dark = semnav.open_source(SAMPLE.parent / "sample-lights-off")
    assert len(dark) == len(lit) == 150
    for i in (0, 59, 60, 109, 110, 149):
        a, b = lit.read(i), dark.read(i)
        assert a.timestamp == b.timestamp
        assert np.array_equal(a.depth, b.depth)
        assert (b.rgb.max() == 0) == (i in DARK)
        if i not in DARK:
            assert np.array_equal(a.rgb, b.rgb)


def test_in_a_rendered_room_the_dark_frames_are_posed_by_depth_within_millimetres(tmp_path):
    """Exact depth and pose (benchmarks/lights_off.py's furnished room, a chest-worn camera
    pitched down): what depth alone is worth where the depth is right."""
    import sys

    sys.path.insert(0, str(SAMPLE.parents[1] / "benchmarks"))
    from lights_off import Case, default_pose, looking_down, run
    from synthetic_room import FURNITURE, write_sequence

    case = Case("rendered walk", range(30, 60), frames=80)
    write_sequence(
        tmp_path / "seq", case.frames, 520.0, looking_down(default_pose), 30.0, boxes=FURNITURE
    )
    r = run(case, tmp_path / "seq", None, True, tmp_path)
    assert r["posed"] == 80 and r["dark_posed"] == 30 and r["by_depth"] == 30
    assert r["dark_max_cm"] < 0.5


def test_a_head_sweeping_in_the_dark_stays_on_the_keyframes_past_the_time_limit(tmp_path):
    """A wearer standing in a mapped room with the lights off, looking left and right: each dark
    frame aligns to the depth of a keyframe colour tracking made, so its pose does not drift and
    tracking by depth goes on past `depth_tracking_max_s`, which bounds only drift away from the
    keyframes (here 1 s; the sweep's 3 s in the dark were lost after 1 s before)."""
    import sys

    sys.path.insert(0, str(SAMPLE.parents[1] / "benchmarks"))
    from lights_off import looking_down, sweep
    from synthetic_room import FURNITURE, write_sequence

    from semnav.eval.trajectory import aligned_position_errors

    frames, lit = 60, 30  # at 10 Hz: one sweep in the light, one in the dark
    write_sequence(tmp_path / "seq", frames, 520.0, looking_down(sweep), 10.0, boxes=FURNITURE)
    source = semnav.open_source(tmp_path / "seq")
    config = SystemConfig()
    config.semantics.segment = False
    config.tracking.depth_tracking_max_s = 1.0
    system = semnav.System(source.camera, config)
    results = []
    for i, frame in enumerate(source.frames()):
        if i >= lit:
            frame = replace(frame, rgb=np.zeros_like(frame.rgb))
        results.append(system.track(frame))
    system.save_trajectory(tmp_path / "estimate.txt")
    assert all(r.state == "ok" and r.by_depth for r in results[lit:])
    on_keyframes = sum(r.depth_on_keyframe for r in results[lit:])
    assert on_keyframes >= (frames - lit) // 2
    assert system.stats()["tracked_by_depth_on_keyframes"] == on_keyframes
    _, errors = aligned_position_errors(
        tmp_path / "seq" / "groundtruth.txt", tmp_path / "estimate.txt"
    )
    assert len(errors) == frames and errors.max() < 0.01


def test_a_loaded_map_anchors_the_dark_too(tmp_path):
    """Keyframes keep their depth surfaces in map files (format 3): the wearer's saved map,
    localised in with the lights off, holds the dark frames to its keyframes as a live one does."""
    source = semnav.open_source(SAMPLE)
    config = SystemConfig()
    config.semantics.segment = False
    config.deterministic = True
    mapping = semnav.System(source.camera, config)
    for frame in source.frames():
        mapping.track(frame)
    mapping.save_map(tmp_path / "sample.map")
    lit = _lit_poses()

    config.localization_only = True
    localised = semnav.System(source.camera, config)
    localised.load_map(tmp_path / "sample.map")
    results = []
    for i, frame in enumerate(semnav.open_source(SAMPLE).frames()):
        if i in DARK:
            frame = replace(frame, rgb=np.zeros_like(frame.rgb))
        results.append(localised.track(frame))
    assert all(r.state == "ok" for r in results[DARK.start : DARK.stop])
    assert all(r.by_depth for r in results[DARK.start : DARK.stop])
    on_keyframes = [i for i in DARK if results[i].depth_on_keyframe]
    assert len(on_keyframes) >= 10
    assert localised.stats()["keyframes_created"] == 0  # the loaded map is not changed
    off = [np.linalg.norm(results[i].T_w_c[:3, 3] - lit[i][:3, 3]) for i in on_keyframes]
    assert max(off) < 0.05
