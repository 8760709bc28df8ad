"""Tracking by depth where colour fails: the lights go off, an active depth camera still sees."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import semnav
from semnav.config import SystemConfig

from tests.conftest import SAMPLE

DARK = range(60, 110)  # of the sample's 150 frames (1.7 s with black colour)


def _run(depth_tracking_max_s: float) -> tuple[list, list[np.ndarray | None], dict]:
    source = semnav.open_source(SAMPLE)
    config = SystemConfig()
    config.semantics.segment = False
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


def _lit_poses() -> list[np.ndarray]:
    source = semnav.open_source(SAMPLE)
    config = SystemConfig()
    config.semantics.segment = False
    system = semnav.System(source.camera, config)
    return [system.track(frame).T_w_c for frame in source.frames()]


def test_frames_in_the_dark_are_posed_by_depth_and_agree_with_the_lit_run():
    results, poses, stats = _run(10.0)
    assert all(r.state == "ok" for r in results)
    assert [i for i, r in enumerate(results) if r.by_depth] == list(DARK)
    assert stats["tracked_by_depth"] == len(DARK)
    assert stats["maps_created"] == 1
    assert all(r.inliers == 0 and not r.new_keyframe for r in results[DARK.start : DARK.stop])
    # Colour back: features found again at once (relocalised in the same map).
    assert not results[DARK.stop].by_depth and results[DARK.stop].inliers >= 50
    # The lit run is colour's estimate; 7-Scenes' depth turns ~9 % more than its colour images
    # do (benchmarks/results/seven_scenes_depth_odometry.md; here 13.99 vs 12.85 degrees over
    # the dark frames), so depth alone ends ~3.4 cm from it after 1.7 s.
    lit = _lit_poses()
    off = [np.linalg.norm(poses[i][:3, 3] - lit[i][:3, 3]) for i in DARK]
    assert max(off) < 0.05, f"dark frames up to {100 * max(off):.1f} cm from the lit run"


def test_without_depth_tracking_the_dark_frames_are_lost():
    results, _, stats = _run(0.0)
    assert [r.state for r in results[DARK.start : DARK.stop]] == ["lost"] * len(DARK)
    assert stats["tracked_by_depth"] == 0
    assert "no features" in results[DARK.start].reason or "inliers" in results[DARK.start].reason


def test_depth_tracking_stops_after_its_time_limit():
    # 0.45 s of depth alone after the last frame with features (13 frames at 30 Hz), then lost.
    results, _, _ = _run(0.45)
    by_depth = [i for i, r in enumerate(results) if r.by_depth]
    assert by_depth == list(range(DARK.start, DARK.start + 13))
    assert results[DARK.start + 13].state == "lost"
    assert "depth_tracking_max_s" in results[DARK.start + 13].reason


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
