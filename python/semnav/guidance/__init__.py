"""Guidance: from the map to the wearer's ears (what to say, when, and how it sounds)."""

from semnav.guidance.announcer import Guide, GuideSettings, Utterance
from semnav.guidance.ask import ask
from semnav.guidance.phrases import PhraseTable, load_phrases
from semnav.guidance.session import GuidanceFrame, GuidanceSession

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
