"""Errors that name the bad input; the CLI prints them as one line, without a traceback."""

from __future__ import annotations


class SemnavError(Exception):
    """Base class of semnav's user-facing errors."""


class ConfigError(SemnavError, ValueError):
    """A configuration file or value is malformed."""


class SourceError(SemnavError, ValueError):
    """A dataset folder, file or frame is missing or malformed."""


class OutputError(SemnavError, OSError):
    """An output folder or file cannot be written, or holds an earlier run."""


def expected(error: BaseException) -> bool:
    """Whether `error` is one semnav raises on purpose for bad input (or the system's
    refusal of a file); anything else reaching the user is a bug in semnav."""
    return isinstance(error, SemnavError) or (isinstance(error, OSError) and bool(error.filename))


def describe(error: BaseException) -> str:
    """One line that names the input and the problem, for any exception."""
    if isinstance(error, SemnavError):
        return str(error)
    if isinstance(error, OSError) and error.filename:
        return f"{error.filename}: {error.strerror or error}"
    text = " ".join(str(error).split()) or type(error).__name__
    if len(text) > 300:
        text = text[:300] + "..."
    return f"unexpected {type(error).__name__}: {text} (a semnav bug: -v shows the traceback)"
