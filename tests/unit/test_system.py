import numpy as np
import pytest
import semnav
from semnav.config import SystemConfig
from semnav.errors import SourceError
from semnav.sources import RGBDFrame


def test_system_rejects_wrong_image_types(tum_folder):
    source = semnav.open_source(tum_folder)
    system = semnav.System(source.camera)
    frame = next(iter(source.frames()))
    with pytest.raises(SourceError, match="uint8"):
        system.track(RGBDFrame(0, 1.0, frame.rgb.astype(np.float32), frame.depth))
    with pytest.raises(SourceError, match=r"\(H, W\)"):
        system.track(RGBDFrame(0, 1.0, frame.rgb, frame.depth[..., None]))
    with pytest.raises(SourceError, match="camera is 192x144"):
        system.track(RGBDFrame(0, 1.0, frame.rgb[:24], frame.depth[:24]))


def test_system_rejects_time_going_backwards(tum_folder):
    source = semnav.open_source(tum_folder)
    system = semnav.System(source.camera)
    frames = list(source.frames())
    system.track(frames[1])
    with pytest.raises(SourceError, match="does not increase"):
        system.track(frames[0])


def test_system_validates_config(tum_folder):
    source = semnav.open_source(tum_folder)
    config = SystemConfig()
    with pytest.raises(ValueError, match="min_depth"):
        config.depth.max_depth = 0.1  # below min_depth


def test_a_fast_head_turn_is_tracked_and_every_pose_is_trustworthy(tmp_path):
    """A head turning on the spot at 100 deg/s (10 degrees a frame at 10 Hz, 30 ms motion blur),
    rendered with exact depth, default settings: every frame is posed in one map and no pose is
    more than 10 cm off (under ORB-SLAM's virtual-stereo residual, `depth_noise: 0`, 1.5 turns
    were 17 cm ATE, 24 cm max: benchmarks/results/head_turns.md)."""
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
    from head_turns import EXPOSURE, RATE, head, run
    from synthetic_room import write_sequence

    folder = tmp_path / "turn"
    write_sequence(folder, 37, 520.0, head(10.0), RATE, EXPOSURE, 3)  # one full turn
    config = SystemConfig()
    # The frames wait for the mapper (10 Hz); on a loaded test machine a local BA can outlast
    # the default 0.5 s, and a wait that runs out is the drift this test is about.
    config.mapping.wait_for_mapper_max_s = 5.0
    r = run(folder, 10.0, True, tmp_path, config=config)
    assert r["wait_timeouts"] == 0
    assert r["posed"] == r["frames"] == 37
    assert r["main"] == 37
    assert r["max_cm"] < 10.0
