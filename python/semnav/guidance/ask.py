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
AHEAD_DEG = 45.0  # "what is ahead?": within this of the heading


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
        raise SourceError(f"{objects_file}: {_why_no_objects(folder)}")
    folder = objects_file.parent  # an objects.json given itself: the run it is in
    try:
        data = json.loads(objects_file.read_text(encoding="utf-8"))
        objects, up = data["objects"], np.asarray(data["floor"]["normal"], float)
    except (json.JSONDecodeError, UnicodeDecodeError, KeyError, TypeError) as error:
        raise SourceError(f"{objects_file}: not a semnav objects file ({error})") from None
    asked = phrases.things_asked(question)
    anything = not asked or all(phrases.asks_anything(word) for word, _ in asked)
    ahead = phrases.asks_ahead(question)
    if anything and ahead:
        return _around(folder, objects, up, phrases, units, ahead=True)
    if anything and (
        asked or phrases.asks_around(question) or phrases.asks_for_anything(question)
    ):  # "what is around me?"; "is there something / anything?" alone
        return _around(folder, objects, up, phrases, units)
    if not asked:
        known = sorted(
            {e.asks[0] for k, e in phrases.names.items() if e.asks and _in_map(k, objects)}
            or {e.asks[0] for e in phrases.names.values() if e.asks}
        )
        return Answer(phrases.say("unknown_question", known=", ".join(known)))
    answers = [
        _answer(folder, objects, up, phrases, units, word, kinds, ahead) for word, kinds in asked
    ]
    if len(answers) == 1:
        return answers[0]
    return Answer(
        "; ".join(a.text for a in answers),
        answers[0].kind,
        [o for a in answers for o in a.objects],
    )


def _answer(
    folder: Path,
    objects: list[dict[str, Any]],
    up: np.ndarray,
    phrases: PhraseTable,
    units: Units,
    word: str,
    kinds: list[str],
    ahead: bool = False,
) -> Answer:
    """One thing asked for: the nearest of each of its kinds in the map, nearest kind first
    ("2 seats; the nearest 0.5 metres, at 1 o'clock"), or that it is not in the map. `ahead`
    ("any obstacles ahead?"): those within AHEAD_DEG of the heading, if there are any."""
    found = [o for o in objects if o.get("class") in kinds]
    if not found:  # "no door in the map" (for "doorway", "doors", "entrance")
        query = phrases.noun(kinds[0])
        return Answer(phrases.say("not_in_map", query=query, Query=query[:1].upper() + query[1:]),
                      kinds[0])  # fmt: skip
    located = _locate(folder, found, up)
    if located is None:
        return Answer(phrases.say("no_pose", name=phrases.name(found[0]["class"])), None, found)
    in_front = [o for o in located if abs(o["bearing_deg"]) <= AHEAD_DEG]
    if ahead and in_front:
        located = in_front
    parts = []
    kinds_near = list(dict.fromkeys(o["class"] for o in located))[:AROUND_COUNT]
    for kind in kinds_near:  # nearest kind first ("obstacle" asks for five kinds)
        of_kind = [o for o in located if o["class"] == kind]
        first = of_kind[0]
        if len(of_kind) == 1:
            parts.append(_one(first, phrases, units))
        else:
            parts.append(
                phrases.say(
                    "answer_more",
                    count=len(of_kind),
                    plural=phrases.plural(kind),
                    distance=phrases.distance(first["distance"], units),
                    hour=clock_hour(first["bearing_deg"]),
                )
            )
    return Answer("; ".join(parts), located[0]["class"], located)


def _around(
    folder: Path,
    objects: list[dict[str, Any]],
    up: np.ndarray,
    phrases: PhraseTable,
    units: Units,
    ahead: bool = False,
) -> Answer:
    """The nearest of each kind within AROUND_M; `ahead`: only those within AHEAD_DEG of the
    heading (about 11 to 1 o'clock)."""
    located = _locate(folder, objects, up)
    if located is None:
        return Answer(phrases.say("position_unknown"))
    near: list[dict[str, Any]] = []
    for o in located:  # the nearest of each kind: an overview, not one kind four times
        if ahead and abs(o["bearing_deg"]) > AHEAD_DEG:
            continue
        if o["distance"] <= AROUND_M and all(n["class"] != o["class"] for n in near):
            near.append(o)
    near = near[:AROUND_COUNT]
    which = "ahead" if ahead else "around"
    if not near:
        distance = phrases.distance(AROUND_M, units)
        return Answer(phrases.say(f"nothing_{which}", distance=distance))
    items = "; ".join(_one(o, phrases, units) for o in near)
    return Answer(phrases.say(which, items=items), None, near)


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
    pose = _last_pose(folder / "trajectory.txt")
    if pose is None:
        return None
    wearer = WearerFrame.from_pose(pose, up)
    located = []
    for o in objects:
        bearing, distance = wearer.locate_object(o)
        located.append({**o, "bearing_deg": bearing, "distance": distance})
    return sorted(located, key=lambda o: o["distance"])


def _why_no_objects(folder: Path) -> str:
    """Why a run folder has no objects.json, from its report when it says."""
    try:
        report = json.loads((folder / "report.json").read_text(encoding="utf-8"))
        reason = report["navigation"]["reason"]
    except (OSError, ValueError, KeyError, TypeError):
        return "no objects.json (a run folder of `semnav run` with navigation on)"
    return f"no objects.json: this run made no navigation map ({reason})"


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
