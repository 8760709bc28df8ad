"""End-to-end tracking on real recordings with ground truth."""

from pathlib import Path

import numpy as np
import semnav
from semnav.config import SystemConfig
from semnav.eval import evaluate_trajectory
from semnav.pipeline import run_sequence

from tests.conftest import SAMPLE, shared


def _run(folder: Path, out: Path, frames: int, deterministic: bool = True):
    config = SystemConfig(deterministic=deterministic)
    outputs = run_sequence(semnav.open_source(folder), out, config, max_frames=frames)
    return outputs, evaluate_trajectory(outputs.groundtruth, outputs.trajectory)


def test_redkitchen_first_100_frames(tmp_path: Path):
    outputs, metrics = _run(shared("7scenes-redkitchen"), tmp_path, 100)
    assert outputs.summary["lost"] == 0
    assert metrics.matched_poses == 100
    assert metrics.ate_rmse < 0.03  # metres; measured 1.2 cm


def test_shipped_sample_tracks_every_frame(tmp_path: Path):
    outputs, metrics = _run(SAMPLE, tmp_path, 150)
    assert outputs.summary["tracked"] == 150
    assert outputs.summary["keyframes"] >= 2
    assert metrics.ate_rmse < 0.03  # measured 1.75 cm


def test_deterministic_mode_reproduces_the_trajectory(tmp_path: Path):
    a, _ = _run(SAMPLE, tmp_path / "a", 40)
    b, _ = _run(SAMPLE, tmp_path / "b", 40)
    assert a.trajectory.read_text() == b.trajectory.read_text()


def test_three_line_api():
    source = semnav.open_source(SAMPLE)
    system = semnav.System(source.camera)
    for frame in source.frames(max_frames=10):
        system.track(frame)
    stamps, poses = system.trajectory()
    assert stamps.shape == (10,) and poses.shape == (10, 4, 4)
    np.testing.assert_allclose(poses[0], np.eye(4), atol=1e-12)  # the world is the first camera


def test_map_plateaus_when_a_short_loop_repeats():
    # The sample's first 40 frames forwards and backwards, three times, with fresh timestamps:
    # keyframes and points must stop growing once the ground is covered.
    source = semnav.open_source(SAMPLE)
    frames = list(source.frames(max_frames=40))
    order = list(range(40)) + list(range(39, -1, -1))
    system = semnav.System(source.camera, SystemConfig(deterministic=True))
    counts = []
    step = 0
    for _ in range(3):
        for i in order:
            f = frames[i]
            system.track(type(f)(step, 1000.0 + step / 30.0, f.rgb, f.depth))
            step += 1
        stats = system.stats()
        counts.append((stats["keyframes"], stats["map_points"]))
    print("keyframes, points after each pass:", counts)
    assert system.stats()["lost"] == 0
    (kf1, pts1), (kf3, pts3) = counts[0], counts[2]
    assert kf3 <= kf1 + 3, counts
    assert pts3 <= 1.2 * pts1, counts
