"""Ask the map: "where is the door?" answered from a run's objects and its last pose."""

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


def ask(
    run: str | Path,
    question: str,
    phrases: PhraseTable | None = None,
    units: Units = "metres",
) -> Answer:
    """Answers `question` from RUN/objects.json and the last pose of RUN/trajectory.txt:
    "doorway, 3 metres, at 2 o'clock"; "no door in the map" when there is none."""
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
    if not kinds:
        known = sorted(
            {e.asks[0] for k, e in phrases.names.items() if e.asks and _in_map(k, objects)}
            or {e.asks[0] for e in phrases.names.values() if e.asks}
        )
        return Answer(phrases.say("unknown_question", known=", ".join(known)))
    found = [o for o in objects if o.get("class") in kinds]
    if not found:
        return Answer(phrases.say("not_in_map", query=word), kinds[0])
    kind = found[0]["class"]
    pose = _last_pose(folder / "trajectory.txt") if folder.is_dir() else None
    if pose is None:
        return Answer(phrases.say("no_pose", name=phrases.name(kind)), kind, found)
    wearer = WearerFrame.from_pose(pose, up)
    located = []
    for o in found:
        bearing, distance = wearer.locate_object(o)
        located.append({**o, "bearing_deg": bearing, "distance": distance})
    located.sort(key=lambda o: o["distance"])
    first = located[0]
    distance = phrases.distance(first["distance"], units)
    hour = clock_hour(first["bearing_deg"])
    if len(located) == 1:
        text = phrases.say(
            "answer", name=phrases.name(first["class"]), distance=distance, hour=hour
        )
    else:
        text = phrases.say(
            "answer_more",
            count=len(located),
            plural=phrases.plural(first["class"]),
            distance=distance,
            hour=hour,
        )
    return Answer(text, first["class"], located)


def _in_map(kind: str, objects: list[dict[str, Any]]) -> bool:
    return any(o.get("class") == kind for o in objects)


def _last_pose(path: Path) -> np.ndarray | None:
    if not path.is_file():
        return None
    from semnav.eval.trajectory import read_trajectory

    poses = read_trajectory(path).poses_se3
    return np.asarray(poses[-1]) if len(poses) else None
