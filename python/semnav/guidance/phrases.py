"""Phrase tables: every sentence semnav speaks comes from configs/guidance/LANG.yaml."""

from __future__ import annotations

import logging
import re
from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from semnav.config import config_dir, format_validation_error, read_yaml
from semnav.errors import ConfigError

log = logging.getLogger("semnav")

Units = Literal["metres", "feet", "steps"]
UNITS = ("metres", "feet", "steps")
TEMPLATES = (
    "object",
    "object_clock",
    "warning",
    "path_clear",
    "tracking_lost",
    "tracking_back",
    "answer",
    "answer_more",
    "not_in_map",
    "no_pose",
    "unknown_question",
)
# Added with "what is around me?": a table written before has none of them, and gets these
# (English) with a warning rather than failing to load.
LATER_TEMPLATES = {
    "around": "around you: {items}",
    "nothing_around": "nothing in the map within {distance}",
    "ahead": "ahead: {items}",
    "nothing_ahead": "nothing in the map ahead within {distance}",
    "position_unknown": "the last position is unknown",
}
LATER_FIELDS = {
    "around": ["around", "near", "nearby", "close", "here", "surroundings"],
    "ahead": ["ahead", "in front of me"],
    "plural_endings": ["s", "es"],
}
DIRECTIONS = (
    "ahead",
    "front-left",
    "front-right",
    "left",
    "right",
    "behind-left",
    "behind-right",
    "behind",
)
STEP_LENGTH_M = 0.7  # a walking step, for distances in steps
FOOT_M = 0.3048


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)


class Sectors(_Strict):
    ahead: float = Field(gt=0, lt=90)
    front: float = Field(gt=0, lt=180)
    side: float = Field(gt=0, lt=180)
    back: float = Field(gt=0, le=180)

    @model_validator(mode="after")
    def _ordered(self) -> Sectors:
        if not self.ahead < self.front < self.side < self.back:
            raise ValueError("sectors must grow: ahead < front < side < back")
        return self


class Unit(_Strict):
    one: str
    many: str


class Name(_Strict):
    say: str = Field(min_length=1)
    plural: str = Field(min_length=1)
    asks: list[str] = Field(default_factory=list)


class PhraseTable(_Strict):
    """The words of one language: directions, units, sentence templates with {fields}, and
    the spoken name (and the question words) of everything the map can hold."""

    language: str
    espeak_voice: str
    decimal: str = "."
    sectors: Sectors
    directions: dict[str, str]
    units: dict[str, Unit]
    templates: dict[str, str]
    names: dict[str, Name]
    around: list[str] = Field(min_length=1)  # words of "what is around me?"
    # Words that ask for whatever is there ("is something near me?"): with an `around` word
    # they ask what is around, not for one kind that lists them among its question words.
    anything: list[str] = Field(default_factory=list)
    ahead: list[str] = Field(default_factory=list)  # words of "what is ahead?" (before the body)
    # Endings a question word may carry (plurals): English s, es; German e, n, en, er, se...
    # (a plural that changes inside, Stuhl / Stühle, is listed as a word of its own).
    plural_endings: list[str] = Field(default_factory=lambda: ["s", "es"])

    @model_validator(mode="before")
    @classmethod
    def _later_fields(cls, data: object) -> object:
        if not isinstance(data, dict):
            return data
        templates = data.get("templates")
        missing = [k for k in LATER_TEMPLATES if isinstance(templates, dict) and k not in templates]
        fields = [k for k in LATER_FIELDS if k not in data]
        if missing or fields:
            log.warning(
                "the %s phrase table has no %s (written for an older semnav): the English "
                "ones are used",
                data.get("language", "given"),
                ", ".join(missing + fields),
            )
            data = dict(data)
            if isinstance(templates, dict):
                data["templates"] = {**{k: LATER_TEMPLATES[k] for k in missing}, **templates}
            for k in fields:
                data[k] = LATER_FIELDS[k]
        return data

    @model_validator(mode="after")
    def _complete(self) -> PhraseTable:
        for field, needed in (
            ("directions", DIRECTIONS),
            ("units", UNITS),
            ("templates", (*TEMPLATES, *LATER_TEMPLATES)),
        ):
            missing = [k for k in needed if k not in getattr(self, field)]
            if missing:
                raise ValueError(f"{field}: missing {', '.join(missing)}")
        return self

    def direction(self, bearing_deg: float) -> str:
        """The direction word of a bearing (degrees from ahead, negative = left)."""
        b, s = abs(bearing_deg), self.sectors
        side = "left" if bearing_deg < 0 else "right"
        if b <= s.ahead:
            key = "ahead"
        elif b <= s.front:
            key = f"front-{side}"
        elif b <= s.side:
            key = side
        elif b <= s.back:
            key = f"behind-{side}"
        else:
            key = "behind"
        return self.directions[key]

    def distance(self, metres: float, units: Units = "metres") -> str:
        """'0.5 metres', '2 metres', '7 feet', '3 steps': a tenth of a metre up to 3 m, half
        metres beyond (what a listener can use); whole feet and steps, at least 1."""
        if units == "metres":
            n = round(metres, 1) if metres < 3.0 else round(metres * 2) / 2
            n = max(n, 0.1)
        else:
            per = FOOT_M if units == "feet" else STEP_LENGTH_M
            n = max(1, round(metres / per))
        text = f"{n:g}".replace(".", self.decimal)
        unit = self.units[units]
        return (unit.one if n == 1 else unit.many).format(n=text)

    def name(self, kind: str) -> str:
        """The spoken name of a map object or class; a kind without a phrase is said by its
        own name (and logged once), never dropped."""
        entry = self.names.get(kind)
        if entry is not None:
            return entry.say
        if kind not in _warned:
            _warned.add(kind)
            log.warning(
                "'%s' has no phrase in the %s table; it is said as '%s'",
                kind,
                self.language,
                kind.replace("_", " "),
            )
        return kind.replace("_", " ")

    def plural(self, kind: str) -> str:
        entry = self.names.get(kind)
        return entry.plural if entry is not None else self.name(kind)

    def say(self, template: str, **fields: object) -> str:
        return self.templates[template].format(**fields)

    def kinds_asked(self, question: str) -> tuple[list[str], str | None]:
        """The map kinds a question asks for ("where is the door?" -> ['doorway']) and the
        word that matched, the first thing asked for; ([], None) when none."""
        asked = self.things_asked(question)
        return (asked[0][1], asked[0][0]) if asked else ([], None)

    def things_asked(self, question: str) -> list[tuple[str, list[str]]]:
        """Each thing a question asks for, in its order, as (the question word, the map kinds
        it names): "is there a table or a chair?" -> [('table', ['table-height surface']),
        ('chair', ['seat'])]. A word inside a longer one asked for ("counter" in "kitchen
        counter"... "stairs" is not inside "downstairs") does not count on its own."""
        text = _words(question)
        ending = "(?:" + "|".join(re.escape(e) for e in self.plural_endings) + ")?"
        spans: list[tuple[int, int, str, str]] = []  # start, end, question word, kind
        for kind, entry in self.names.items():
            for ask in entry.asks:
                a = ask.lower()
                for m in re.finditer(rf"\b{re.escape(a)}{ending}\b", text):
                    spans.append((m.start(), m.end(), a, kind))
        kept = [
            s
            for s in spans
            if not any(o[0] <= s[0] and s[1] <= o[1] and o[1] - o[0] > s[1] - s[0] for o in spans)
        ]
        things: dict[tuple[int, int], tuple[str, list[str]]] = {}
        for start, end, word, kind in sorted(kept, key=lambda s: s[:2]):  # the table's order
            held = things.setdefault((start, end), (word, []))
            if len(word) > len(held[0]):  # the span's longest question word names it
                things[(start, end)] = held = (word, held[1])
            if kind not in held[1]:
                held[1].append(kind)
        out: list[tuple[str, list[str]]] = []
        answered: set[str] = set()
        for word, kinds in things.values():  # "door or doorway": one thing; each kind once
            new = [k for k in kinds if k not in answered]
            if new:
                out.append((word, new))
                answered.update(new)
        return out

    def asks_around(self, question: str) -> bool:
        """Whether a question asks what is around ("what is around me?", "what's near")."""
        return _has_any(question, self.around)

    def asks_ahead(self, question: str) -> bool:
        """Whether a question asks what is ahead ("what's in front of me?", "ist etwas vor mir")."""
        return _has_any(question, self.ahead)

    def noun(self, kind: str) -> str:
        """The word a question for `kind` is answered with when it is not there ("no door in
        the map" for "doorway"): its first question word."""
        entry = self.names.get(kind)
        return entry.asks[0] if entry is not None and entry.asks else self.name(kind)

    def asks_for_anything(self, question: str) -> bool:
        """Whether the question has a word for whatever is there ("is there anything?")."""
        return _has_any(question, self.anything)

    def asks_anything(self, word: str | None) -> bool:
        """Whether the word a question matched asks for whatever is there ("something")."""
        return word is not None and word.lower() in {w.lower() for w in self.anything}


def _words(question: str) -> str:
    """The question's words, lower case, one space apart."""
    return " ".join(re.findall(r"[\w'-]+", question.lower()))


def _has_any(question: str, words: list[str]) -> bool:
    text = _words(question)
    return any(re.search(rf"\b{re.escape(w.lower())}\b", text) for w in words)


_warned: set[str] = set()


def load_phrases(language_or_path: str | Path = "en") -> PhraseTable:
    """A shipped table by language (configs/guidance/LANG.yaml) or a YAML file."""
    path = Path(language_or_path)
    if not path.is_file():
        path = config_dir() / "guidance" / f"{language_or_path}.yaml"
    if not path.is_file():
        shipped = sorted(p.stem for p in (config_dir() / "guidance").glob("*.yaml"))
        raise ConfigError(
            f"no phrase table for language '{language_or_path}' (shipped: {', '.join(shipped)}; "
            "or give a YAML file)"
        )
    try:
        return PhraseTable.model_validate(read_yaml(path))
    except ValidationError as error:
        raise ConfigError(f"{path}: {format_validation_error(error)}") from None
