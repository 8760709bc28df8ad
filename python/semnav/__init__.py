"""semnav: semantic RGB-D visual SLAM for a wearable navigation aid."""

from semnav._version import __version__

__all__ = ["System", "SystemConfig", "__version__", "open_source"]


def __getattr__(name: str):  # lazy: `import semnav` stays cheap for the CLI's --version
    if name == "System":
        from semnav.system import System

        return System
    if name == "SystemConfig":
        from semnav.config import SystemConfig

        return SystemConfig
    if name == "open_source":
        from semnav.sources import open_source

        return open_source
    raise AttributeError(f"module 'semnav' has no attribute {name!r}")
