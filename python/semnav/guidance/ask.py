"""Ask the map: "where is the door?" or "what is around me?" answered from a run's objects
and its last pose."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from semnav.errors import SourceError
from semnav.guidance.phrases import PhraseTable, Units, load_phrases
from semnav.wearer import WearerFrame, clock_hour


@dataclass
class Answer:
    text: str
    kind: str | None = None  # what the question asked for (a map kind)
    objects: list[dict[str, Any]] = field(default_factory=list)  # nearest first


AROUND_M = 5.0  # "what is around me?": the nearest of each kind this near (footprint) ...
AROUND_COUNT = 4  # ... at most this many kinds, nearest first: more is too long to listen to


def ask(
    run: str | Path,
    question: str,
    phrases: PhraseTable | None = None,
    units: Units = "metres",
) -> Answer:
    """Answers `question` from RUN/objects.json and the last pose of RUN/trajectory.txt:
    "doorway, 3 metres, at 2 o'clock"; "no door in the map" when there is none; for "what is
    around me?" the nearest object of each kind within AROUND_M, whatever they are."""
    phrases = phrases or load_phrases("en")
    folder = Path(run)
    if not folder.exists():
        raise SourceError(f"{folder}: no such folder or file")
    if folder.is_dir() and not (folder / "objects.json").exists() and (folder / "latest").is_dir():
        folder = folder / "latest"  # `semnav serve`'s OUT: its newest run
    objects_file = folder / "objects.json" if folder.is_dir() else folder
    if not objects_file.is_file():
        raise SourceError(
            f"{objects_file}: no objects.json (a run folder of `semnav run` with navigation on)"
        )
    try:
        data = json.loads(objects_file.read_text(encoding="utf-8"))
        objects, up = data["objects"], np.asarray(data["floor"]["normal"], float)
    except (json.JSONDecodeError, UnicodeDecodeError, KeyError, TypeError) as error:
        raise SourceError(f"{objects_file}: not a semnav objects file ({error})") from None
    kinds, word = phrases.kinds_asked(question)
    if (not kinds or phrases.asks_anything(word)) and phrases.asks_around(question):
        return _around(folder, objects, up, phrases, units)
    if not kinds:
        known = sorted(
            {e.asks[0] for k, e in phrases.names.items() if e.asks and _in_map(k, objects)}
            or {e.asks[0] for e in phrases.names.values() if e.asks}
        )
        return Answer(phrases.say("unknown_question", known=", ".join(known)))
    found = [o for o in objects if o.get("class") in kinds]
    if not found:  # "no door in the map"; "is there something?": "no obstacle in the map"
        query = phrases.name(kinds[0]) if phrases.asks_anything(word) else word
        return Answer(phrases.say("not_in_map", query=query), kinds[0])
    kind = found[0]["class"]
    located = _locate(folder, found, up)
    if located is None:
        return Answer(phrases.say("no_pose", name=phrases.name(kind)), kind, found)
    first = located[0]
    distance = phrases.distance(first["distance"], units)
    hour = clock_hour(first["bearing_deg"])
    if len(located) == 1:
        text = _one(first, phrases, units)
    else:
        text = phrases.say(
            "answer_more",
            count=len(located),
            plural=phrases.plural(first["class"]),
            distance=distance,
            hour=hour,
        )
    return Answer(text, first["class"], located)


def _around(
    folder: Path, objects: list[dict[str, Any]], up: np.ndarray, phrases: PhraseTable, units: Units
) -> Answer:
    located = _locate(folder, objects, up)
    if located is None:
        return Answer(phrases.say("position_unknown"))
    near: list[dict[str, Any]] = []
    for o in located:  # the nearest of each kind: an overview, not one kind four times
        if o["distance"] <= AROUND_M and all(n["class"] != o["class"] for n in near):
            near.append(o)
    near = near[:AROUND_COUNT]
    if not near:
        return Answer(phrases.say("nothing_around", distance=phrases.distance(AROUND_M, units)))
    items = "; ".join(_one(o, phrases, units) for o in near)
    return Answer(phrases.say("around", items=items), None, near)


def _one(o: dict[str, Any], phrases: PhraseTable, units: Units) -> str:
    """'seat, 0.5 metres, at 1 o'clock'"""
    return phrases.say(
        "answer",
        name=phrases.name(o["class"]),
        distance=phrases.distance(o["distance"], units),
        hour=clock_hour(o["bearing_deg"]),
    )


def _locate(
    folder: Path, objects: list[dict[str, Any]], up: np.ndarray
) -> list[dict[str, Any]] | None:
    """The objects with bearing and distance from the run's last pose, nearest first; None
    when the run has no pose."""
    pose = _last_pose(folder / "trajectory.txt") if folder.is_dir() else None
    if pose is None:
        return None
    wearer = WearerFrame.from_pose(pose, up)
    located = []
    for o in objects:
        bearing, distance = wearer.locate_object(o)
        located.append({**o, "bearing_deg": bearing, "distance": distance})
    return sorted(located, key=lambda o: o["distance"])


def _in_map(kind: str, objects: list[dict[str, Any]]) -> bool:
    return any(o.get("class") == kind for o in objects)


def _last_pose(path: Path) -> np.ndarray | None:
    """The run's last pose; None before anything was tracked (a live run's first seconds). A
    live run's trajectory.txt may end in a line being written: that line is not read."""
    if not path.is_file():
        return None
    from semnav.eval.trajectory import parse_tum, pose_of_row, read_text

    text = read_text(path)
    if text and not text.endswith("\n"):
        text = text[: text.rfind("\n") + 1]
    rows = parse_tum(text, path)
    return pose_of_row(rows[-1]) if len(rows) else None
