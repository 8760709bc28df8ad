"""What to say, and when: the guidance policy.

Priorities: safety (corridor hazards while moving; tracking lost) > objects (what is around,
once the wearer stands still: the paper's trigger) > information ("path clear" once after a
warning). Silence when the way is clear. The same hazard is said again only when it came
clearly closer; the same object not within `object_repeat_s`. While walking, at most one
non-safety sentence per `walking_gap_s`. Verbosity: quiet = safety only; normal = safety, up to
three objects when standing still, "path clear"; chatty = up to five objects, clock-face
directions.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

from semnav.guidance.hazards import Hazard
from semnav.guidance.motion import STILL, TURNING, UNKNOWN, WALKING, Motion
from semnav.guidance.phrases import PhraseTable, Units
from semnav.wearer import clock_hour

SAFETY, OBJECT, INFO = 0, 1, 2
PRIORITY_NAMES = {SAFETY: "safety", OBJECT: "object", INFO: "info"}
Verbosity = Literal["quiet", "normal", "chatty"]
OBJECTS_WHEN_STILL = {"quiet": 0, "normal": 3, "chatty": 5}


@dataclass(frozen=True)
class GuideSettings:
    verbosity: Verbosity = "normal"
    units: Units = "metres"
    clock: bool = False  # "chair at 10 o'clock, 2 metres" instead of "front-left"
    walking_gap_s: float = 3.0  # at most one non-safety sentence this often while walking
    object_repeat_s: float = 30.0  # an object is not said again within this
    hazard_repeat_s: float = 10.0  # a hazard still there is said again after this
    closer_ratio: float = 0.6  # ... or sooner once this much closer
    closer_min_s: float = 1.5
    path_clear_after_s: float = 2.0  # corridor free this long after a warning
    lost_after_s: float = 1.0  # tracking lost this long is said
    max_object_distance: float = 5.0


@dataclass
class Utterance:
    t: float  # timestamp of the frame that decided it
    priority: int
    kind: str  # "warning", "object", "path clear", "tracking"
    text: str
    object_ids: list[str] = field(default_factory=list)
    bearing_deg: float | None = None
    distance_m: float | None = None
    time_to_contact_s: float | None = None
    motion: str = UNKNOWN

    def record(self) -> dict[str, Any]:
        return {
            "t": round(self.t, 6),
            "priority": PRIORITY_NAMES[self.priority],
            "kind": self.kind,
            "text": self.text,
            "object_ids": self.object_ids,
            "bearing_deg": None if self.bearing_deg is None else round(self.bearing_deg, 1),
            "distance_m": None if self.distance_m is None else round(self.distance_m, 3),
            "time_to_contact_s": None
            if self.time_to_contact_s is None
            else round(self.time_to_contact_s, 2),
            "motion": self.motion,
        }


class Guide:
    """Decides, frame by frame, what is worth saying."""

    def __init__(self, phrases: PhraseTable, settings: GuideSettings | None = None) -> None:
        self.phrases = phrases
        self.settings = settings or GuideSettings()
        self._hazards_said: dict[int, tuple[float, float]] = {}  # id -> (t, distance)
        self._objects_said: dict[str, float] = {}  # id -> t
        self._last_non_safety = -1e9
        self._last_warning: float | None = None  # None: nothing to clear
        self._hazard_seen = -1e9
        self._tracked_once = False
        self._lost_said = False
        self._still_done = False
        self._pending: list[Utterance] = []  # objects still to say while standing

    def step(
        self,
        t: float,
        motion: Motion,
        hazards: list[Hazard],
        objects_in_view: Any = None,
        voice_free: bool = True,
    ) -> list[Utterance]:
        """This frame's sentences, most urgent first. `objects_in_view`: () -> objects (each
        with id, kind, distance, bearing_deg), called only when the wearer has just stopped;
        they are said one by one while the wearer stands and the voice is free, and forgotten
        once they walk on (stale by then)."""
        out: list[Utterance] = []
        s = self.settings
        if motion.state == UNKNOWN:  # lost (or not started): no warning can be given
            self._pending = []
            if self._tracked_once and not self._lost_said and t - motion.since >= s.lost_after_s:
                self._lost_said = True
                out.append(self._status(t, "tracking_lost", motion))
            return out
        self._tracked_once = True
        if self._lost_said:
            self._lost_said = False
            out.append(self._status(t, "tracking_back", motion))
        if motion.state in (WALKING, TURNING):
            self._still_done = False
            self._pending = []
            out.extend(self._warnings(t, motion, hazards))
            self._path_clear(t, motion, hazards, out)
        elif motion.state == STILL:
            if not self._still_done:
                self._still_done = True
                self._pending = self._objects(
                    t, motion, objects_in_view() if objects_in_view else []
                )
            if self._pending and voice_free and not out:
                u = self._pending.pop(0)
                u.t = t
                self._objects_said[u.object_ids[0]] = t
                self._last_non_safety = t
                out.append(u)
        return out

    def _status(self, t: float, template: str, motion: Motion) -> Utterance:
        return Utterance(t, SAFETY, "tracking", self.phrases.say(template), motion=motion.state)

    def _warnings(self, t: float, motion: Motion, hazards: list[Hazard]) -> list[Utterance]:
        s = self.settings
        out = []
        if hazards:
            self._hazard_seen = t
        for h in hazards:
            said = self._hazards_said.get(h.id)
            if said is not None:
                t_said, d_said = said
                closer = h.distance <= s.closer_ratio * d_said and t - t_said >= s.closer_min_s
                if not closer and t - t_said < s.hazard_repeat_s:
                    continue
            self._hazards_said[h.id] = (t, h.distance)
            self._last_warning = t
            ttc = h.distance / motion.forward_speed if motion.forward_speed > 0.1 else None
            text = self.phrases.say(
                "warning",
                name=self.phrases.name(h.kind),
                direction=self.phrases.direction(h.bearing_deg),
                distance=self.phrases.distance(h.distance, s.units),
            )
            out.append(
                Utterance(
                    t,
                    SAFETY,
                    "warning",
                    text,
                    [f"hazard-{h.id}"],
                    h.bearing_deg,
                    h.distance,
                    ttc,
                    motion.state,
                )
            )
        return out

    def _path_clear(
        self, t: float, motion: Motion, hazards: list[Hazard], out: list[Utterance]
    ) -> None:
        s = self.settings
        if s.verbosity == "quiet" or self._last_warning is None or hazards or out:
            return
        if t - self._hazard_seen < s.path_clear_after_s:
            return
        if motion.state == WALKING and t - self._last_non_safety < s.walking_gap_s:
            return
        self._last_warning = None  # said once; not again until another warning
        self._last_non_safety = t
        out.append(
            Utterance(t, INFO, "path clear", self.phrases.say("path_clear"), motion=motion.state)
        )

    def _objects(self, t: float, motion: Motion, objects: list[dict[str, Any]]) -> list[Utterance]:
        s = self.settings
        limit = OBJECTS_WHEN_STILL[s.verbosity]
        out: list[Utterance] = []
        for o in sorted(objects, key=lambda o: o["distance"]):
            if len(out) >= limit or o["distance"] > s.max_object_distance:
                break
            key = str(o["id"])
            if t - self._objects_said.get(key, -1e9) < s.object_repeat_s:
                continue
            name = self.phrases.name(o["kind"])
            distance = self.phrases.distance(o["distance"], s.units)
            if s.clock or s.verbosity == "chatty":
                text = self.phrases.say(
                    "object_clock", name=name, hour=clock_hour(o["bearing_deg"]), distance=distance
                )
            else:
                text = self.phrases.say(
                    "object",
                    name=name,
                    direction=self.phrases.direction(o["bearing_deg"]),
                    distance=distance,
                )
            out.append(
                Utterance(
                    t,
                    OBJECT,
                    "object",
                    text,
                    [key],
                    o["bearing_deg"],
                    o["distance"],
                    None,
                    motion.state,
                )
            )
        return out
