"""Errors that name the bad input; the CLI prints them without a traceback."""


class SemnavError(Exception):
    """Base class of semnav's user-facing errors."""


class ConfigError(SemnavError, ValueError):
    """A configuration file or value is malformed."""


class SourceError(SemnavError, ValueError):
    """A dataset folder, file or frame is missing or malformed."""
