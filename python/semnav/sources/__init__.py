"""RGB-D sources: dataset folders (TUM RGB-D, 7-Scenes) yielding `RGBDFrame`s."""

from semnav.sources.frame import FrameError, RGBDFrame, Source
from semnav.sources.open import open_source
from semnav.sources.sevenscenes import SevenScenesSource
from semnav.sources.tum import TumSource

__all__ = ["FrameError", "RGBDFrame", "SevenScenesSource", "Source", "TumSource", "open_source"]
