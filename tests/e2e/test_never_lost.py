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
    assert sfm_ate(r) < 0.015  # measured 0.7-0.8 cm


def test_jump_every_frame_has_a_pose_soon_after(atlas, tmp_path: Path):
    r = atlas.run_case(atlas.cases()["jump"], "shipped", tmp_path)
    assert r["frames_to_pose_after"] <= 5 and r["lost_after_first_pose"] == 0, how_it_went(r)
    # Relocalised at once, or a new map that is usually (not always: see
    # benchmarks/results/atlas.md) merged back by the end: either way the run's main map is
    # right, and every frame after the jump has a pose in some map.
    assert r["posed_any_map"] >= r["frames"] - 5
    assert r["main_map_frames"] >= 200
    assert sfm_ate(r) < 0.05, how_it_went(r)


def ate_over(work: Path, reference: str, keep) -> float:
    """ATE (SE3) of run_case's trajectory in `work` over the fed positions `keep` accepts
    (its timestamps run at 30 Hz from 1000 s when the case is restamped)."""
    from semnav.eval import evaluate_trajectory

    lines = (work / "trajectory.txt").read_text().splitlines()
    kept = [
        ln
        for ln in lines
        if ln and ln[0] != "#" and keep(round((float(ln.split()[0]) - 1000.0) * 30))
    ]
    subset = work / "trajectory_subset.txt"
    subset.write_text("\n".join(kept) + "\n")
    return evaluate_trajectory(work / f"ref_{reference}", subset).ate_rmse


def how_it_went(r: dict) -> str:
    """What a failed check prints: the run's counts, its state and map changes, its seams."""
    keys = ("maps_created", "maps_merged", "loops_closed", "relocalisations", "main_map_frames")
    return (
        " ".join(f"{k}={r[k]}" for k in keys)
        + f" transitions={r['transitions']} seam={r['seam']}"
        + f" ate={r.get('ate_groundtruth_sfm.txt')} max={r.get('ate_max_groundtruth_sfm.txt')}"
    )


def sfm_ate(r: dict) -> float:
    """The run's ATE against the SfM reference: a failed check naming the run, not a
    TypeError, when there is none (a reference that did not read, no main-map frames)."""
    ate = r.get("ate_groundtruth_sfm.txt")
    assert ate is not None, "no ATE against groundtruth_sfm.txt: " + how_it_went(r)
    return ate


def test_forced_new_map_is_merged_when_the_start_is_seen_again(atlas, tmp_path: Path):
    r = atlas.run_case(atlas.cases()["revisit-merge"], "shipped", tmp_path)
    assert r["maps_merged"] >= 1, how_it_went(r)  # the revisit's new map joined the first
    assert r["main_map_frames"] >= 330, how_it_went(r)  # 200 + the revisit's frames after it
    # The merge is judged where it acts: the first map's frames and the revisit's, one frame.
    seam = ate_over(
        tmp_path, "groundtruth_sfm.txt", lambda position: position < 200 or position >= 400
    )
    assert seam < 0.015, how_it_went(r)  # measured 0.74 cm
    # The middle part (frames 350-549, the map forced after the jump) joins the main map too
    # when tracking carries that map on to the revisit (the extractor of issue 13 does, the one
    # before lost track there and started a third map); what that map drifted before it met
    # the first one nothing corrects (it shares no view with the first map): 2.2 cm over all.
    assert sfm_ate(r) < 0.03, how_it_went(r)
