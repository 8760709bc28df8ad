"""RGB-D sources: dataset folders (TUM RGB-D, 7-Scenes), RealSense recordings and live
cameras (RealSense, OAK-D, OpenNI2), all yielding `RGBDFrame`s."""

from semnav.sources.frame import FrameError, RGBDFrame, Source
from semnav.sources.open import is_stream, open_source
from semnav.sources.sevenscenes import SevenScenesSource
from semnav.sources.stream import ReplayCamera, StreamSource
from semnav.sources.tum import TumSource

__all__ = [
    "FrameError",
    "RGBDFrame",
    "ReplayCamera",
    "SevenScenesSource",
    "Source",
    "StreamSource",
    "TumSource",
    "is_stream",
    "open_source",
]
