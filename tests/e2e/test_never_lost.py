"""Never lost, on redkitchen (skipped without ../shared/data): the blackout and the jump
sequences of benchmarks/atlas.py, and a revisit that must merge the maps."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

from tests.conftest import ROOT, shared

sys.path.insert(0, str(ROOT / "benchmarks"))


@pytest.fixture(scope="module")
def atlas():
    shared("7scenes-redkitchen")  # skips when absent
    import atlas as module

    return module


def test_blackout_relocalises_in_the_same_map(atlas, tmp_path: Path):
    r = atlas.run_case(atlas.cases()["blackout"], "shipped", tmp_path)
    assert r["lost"] == 200  # the black frames, and only them
    assert r["frames_to_pose_after"] <= 10 and r["map_after"] == 0
    assert r["main_map_frames"] == 800
    assert r["ate_groundtruth_sfm.txt"] < 0.015  # measured 0.7-0.8 cm


def test_jump_every_frame_has_a_pose_soon_after(atlas, tmp_path: Path):
    r = atlas.run_case(atlas.cases()["jump"], "shipped", tmp_path)
    assert r["frames_to_pose_after"] <= 5 and r["lost_after_first_pose"] == 0
    # Relocalised at once, or a new map that is usually (not always: see
    # benchmarks/results/atlas.md) merged back by the end: either way the run's main map is
    # right, and every frame after the jump has a pose in some map.
    assert r["posed_any_map"] >= r["frames"] - 5
    assert r["main_map_frames"] >= 200
    assert r["ate_groundtruth_sfm.txt"] < 0.05


def test_forced_new_map_is_merged_when_the_start_is_seen_again(atlas, tmp_path: Path):
    r = atlas.run_case(atlas.cases()["revisit-merge"], "shipped", tmp_path)
    assert r["maps_merged"] >= 1  # the revisit's new map joined the first
    assert r["main_map_frames"] >= 330  # 200 + the revisit's frames after its new map
    assert r["ate_groundtruth_sfm.txt"] < 0.015
