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
