"""A place recognised by its look alone is checked against the depth camera: repeated texture
can match a wrong place whose geometry differs, and the depth then sees through the map."""

from __future__ import annotations

import logging
import re
import sys
from dataclasses import replace

import numpy as np
import pytest
import semnav
from semnav import _core
from semnav.config import SystemConfig
from semnav.eval.trajectory import aligned_position_errors

from tests.conftest import SAMPLE


@pytest.fixture
def core_debug_log():
    """The core logs at debug level for one test (where the checks that pass are logged)."""
    yield lambda: _core.set_log_level(0)
    _core.set_log_level(2)  # warnings, the core's own default


def test_a_wrong_place_with_the_same_texture_is_refused_and_the_right_one_merged(tmp_path, caplog):
    """The rendered room's walls repeat their texture every 1.6 m, and its furniture wears
    the walls' textures. A head turning through 150 degrees in the dark (no depth tracking)
    comes back where the map has not been; before the check it was relocalised 1.6 m from the
    truth against the first keyframes and reported tracked. Now the depth refutes it and a new
    map starts there instead. Turning on, the new map's keyframes see the left wall, whose
    pattern the first map saw on a shelf: the match's points all agreed with the query's depth
    (the copy lines up, what stands behind it is only occluded), so the maps were merged 90
    degrees and 0.8 m off. The query side's points seen from the match's side (what stands in
    front of the wall floats in free space in front of the shelf) refuse it now, and the maps
    are merged where the turn comes round to its start."""
    sys.path.insert(0, str(SAMPLE.parents[1] / "benchmarks"))
    from head_turns import head
    from lights_off import CASES, looking_down
    from synthetic_room import FURNITURE, write_sequence

    case = CASES["turn"]
    folder = tmp_path / "seq"
    write_sequence(
        folder, case.frames, 520.0, looking_down(head(case.step_deg)), case.rate, boxes=FURNITURE
    )
    source = semnav.open_source(folder)
    config = SystemConfig()
    config.semantics.segment = False
    config.tracking.depth_tracking_max_s = 0.0
    caplog.set_level(logging.INFO, logger="semnav.core")
    system = semnav.System(source.camera, config)
    results = []
    for i, frame in enumerate(source.frames()):
        if i in case.dark:
            frame = replace(frame, rgb=np.zeros_like(frame.rgb))
        results.append(system.track(frame))
    system.finish()
    back = results[case.dark.stop]
    assert all(r.state == "ok" for r in results[: case.dark.start])
    assert back.state == "ok" and not back.relocalized and back.new_map
    assert "a wrong place that looks the same: refused" in caplog.text
    assert system.stats()["places_refused_by_depth"] >= 1

    assert re.search(r"place check: .*from the match's side .*refused", caplog.text)
    assert system.stats()["maps_merged"] == 1
    system.save_trajectory(tmp_path / "estimate.txt")
    times, errors = aligned_position_errors(folder / "groundtruth.txt", tmp_path / "estimate.txt")
    assert len(times) == sum(r.state == "ok" for r in results)  # every posed frame, one map
    assert errors.max() < 0.10  # no pose reported tracked is 10 cm off (40 cm before)


def test_right_relocalisations_pass_the_check(caplog, core_debug_log):
    """The sample with a blackout (black colour, no depth) of 20 frames: it is relocalised
    where it was, in the same map, by a check that decided on the map's points."""
    source = semnav.open_source(SAMPLE)
    config = SystemConfig()
    config.semantics.segment = False
    caplog.set_level(logging.DEBUG, logger="semnav.core")
    system = semnav.System(source.camera, config)
    core_debug_log()
    states = []
    for i, frame in enumerate(source.frames()):
        if 60 <= i < 80:
            frame = replace(frame, rgb=np.zeros_like(frame.rgb), depth=np.zeros_like(frame.depth))
        result = system.track(frame)
        states.append((result.state, result.relocalized, result.map_id))
    system.finish()
    after = states[80:]
    assert all(state == "ok" and map_id == 0 for state, _, map_id in after)
    assert after[0][1]
    assert system.stats()["places_refused_by_depth"] == 0
    checks = re.findall(r"depth confirms (\d+) map points and sees through (\d+)", caplog.text)
    assert checks and all(
        int(c) + int(t) >= 20 and int(t) < 0.25 * (int(c) + int(t)) for c, t in checks
    )


def test_a_look_alike_further_off_than_drift_could_take_is_not_closed_as_a_loop(
    tmp_path, caplog, core_debug_log
):
    """The head turning in place at 5 degrees a frame (benchmarks/head_turns.py): coming round,
    keyframes recognise both the place they left and its copy 1.6 m along the wall (the room's
    texture repeats; a flat wall shifted along itself agrees with any depth check). Two
    consecutive keyframes agreed on the copy, and a loop was closed with a 1.55 m correction
    after 0.33 m of way. A correction is drift only up to 0.3 m + 20 % of the way between the
    two keyframes: the copy is refused, the true loop (2 cm) is closed."""
    sys.path.insert(0, str(SAMPLE.parents[1] / "benchmarks"))
    from head_turns import EXPOSURE, RATE, head
    from synthetic_room import write_sequence

    folder = tmp_path / "turn"
    write_sequence(folder, 109, 520.0, head(5.0), RATE, EXPOSURE, 3)
    source = semnav.open_source(folder)
    config = SystemConfig()
    config.semantics.segment = False
    config.deterministic = True  # which keyframes see the copy depends on the mapper's timing
    caplog.set_level(logging.DEBUG, logger="semnav.core")
    system = semnav.System(source.camera, config)
    core_debug_log()
    results = [system.track(frame) for frame in source.frames()]
    system.finish()
    assert all(r.state == "ok" for r in results)
    assert re.search(r"loop candidate refused: a [\d.]+ m correction .* is not drift", caplog.text)
    assert system.stats()["loops_refused_beyond_drift"] >= 1
    closed = [e for e in system.events() if e["kind"] == "loop_closed"]
    assert len(closed) >= 1 and system.stats()["loops_closed"] == len(closed)
    corrected_mm = [int(re.search(r"corrected (\d+) mm", e["detail"]).group(1)) for e in closed]
    assert max(corrected_mm) < 100, corrected_mm
    system.save_trajectory(tmp_path / "estimate.txt")
    _, errors = aligned_position_errors(folder / "groundtruth.txt", tmp_path / "estimate.txt")
    assert len(errors) == len(results) and errors.max() < 0.05
