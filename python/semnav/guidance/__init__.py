"""Guidance: from the map to the wearer's ears (what to say, when, and how it sounds)."""

from __future__ import annotations

import importlib
from typing import Any

# Eager: light, and `ask` is also a submodule's name, which the function must win.
from semnav.guidance.ask import ask
from semnav.guidance.phrases import PhraseTable, load_phrases

__all__ = [
    "Guide",
    "GuideSettings",
    "GuidanceFrame",
    "GuidanceSession",
    "PhraseTable",
    "Utterance",
    "ask",
    "load_phrases",
]
# Lazy, so that `semnav ask` (a button press on a device) does not load the announcer's
# geometry (scipy) to answer from a file.
_WHERE = {
    "Guide": "announcer",
    "GuideSettings": "announcer",
    "Utterance": "announcer",
    "GuidanceFrame": "session",
    "GuidanceSession": "session",
}


def __getattr__(name: str) -> Any:
    if name not in _WHERE:
        raise AttributeError(f"module 'semnav.guidance' has no attribute {name!r}")
    return getattr(importlib.import_module(f"semnav.guidance.{_WHERE[name]}"), name)
