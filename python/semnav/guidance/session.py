"""The guidance of one run: frames in, sentences out (guidance.jsonl, guidance.wav, the sound
card).

Each tracked frame goes to a worker thread (tracking never waits for it; when it falls behind
the oldest frame is dropped and counted): the floor is kept up to date from the frame's depth,
the motion state from its pose, corridor hazards from its depth; when the wearer has just
stopped, the objects in view are found from the last second's depth. Sentences are
synthesized, panned to their bearing, placed on the run's timeline (one voice: a warning cuts
a less urgent sentence short) and played live where there is a sound card.
"""

from __future__ import annotations

import json
import logging
import queue
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from semnav.config import CameraConfig
from semnav.guidance.announcer import SAFETY, Guide, GuideSettings, Utterance
from semnav.guidance.hazards import CorridorDetector, CorridorSettings, HazardTracker
from semnav.guidance.motion import MotionSettings, MotionTracker
from semnav.guidance.phrases import PhraseTable
from semnav.guidance.speech import SAMPLE_RATE, LivePlayer, Speech, Voice, earcon, pan, write_wav
from semnav.navigation import ObjectTracks
from semnav.stopping import join_or_leave
from semnav.wearer import WearerFrame

log = logging.getLogger("semnav")

CLOUD_MAX_DEPTH_M = 6.0  # depth beyond this is too noisy to fit a floor or find objects
WORDS_PER_SECOND = 175 / 60  # to time sentences on the timeline when nothing is synthesized


@dataclass
class GuidanceFrame:
    index: int
    t: float  # the frame's timestamp
    arrival: float  # time.perf_counter() when the frame reached semnav
    T_w_c: np.ndarray | None  # None: not tracked
    depth: np.ndarray | None  # metres


class FloorEstimate:
    """The floor plane in the map frame, fitted from frames' depth (RANSAC with the camera's
    image-up as the only prior), refreshed every `refit_s`. A refit that moves the floor by
    more than `max_jump_m` at the wearer's feet is believed only when three refits in a row
    agree (the wearer went down a step), so a lower floor seen ahead of a step down does not
    replace the one underfoot."""

    def __init__(self, refit_s: float = 2.0, max_jump_m: float = 0.08) -> None:
        self.refit_s = refit_s
        self.max_jump_m = max_jump_m
        self.floor: tuple[np.ndarray, float] | None = None
        self._last = -1e9
        self._pending: list[tuple[np.ndarray, float]] = []

    def due(self, t: float) -> bool:
        return t - self._last >= (self.refit_s if self.floor is not None else 0.2)

    def update(self, t: float, points_w: np.ndarray, T_w_c: np.ndarray) -> None:
        from semnav import _core

        if not self.due(t):
            return
        self._last = t
        up = self.floor[0] if self.floor is not None else -T_w_c[:3, 1]
        fit = _core.fit_floor(np.ascontiguousarray(points_w), list(up), list(T_w_c[:3, 3]))
        if fit is None:
            return
        normal, d = np.asarray(fit[0]), float(fit[1])
        if self.floor is None:
            self.floor = (normal, d)
            return
        foot = T_w_c[:3, 3]
        jump = abs((normal @ foot + d) - (self.floor[0] @ foot + self.floor[1]))
        if jump <= self.max_jump_m:
            self.floor, self._pending = (normal, d), []
            return
        self._pending.append((normal, d))
        if len(self._pending) >= 3:
            heights = [n @ foot + dd for n, dd in self._pending[-3:]]
            if max(heights) - min(heights) <= self.max_jump_m:
                self.floor, self._pending = (normal, d), []


class ObjectsInView:
    """Objects in front of the wearer from the last second's depth: a small navigation map of a
    few recent frames, its objects given stable ids, with distance to their nearest edge."""

    def __init__(self, camera: CameraConfig, keep: int = 6, every_s: float = 0.2) -> None:
        self.camera = camera
        self._clouds: deque[np.ndarray] = deque(maxlen=keep)
        self._every_s = every_s
        self._last = -1e9
        self.tracks = ObjectTracks(match_m=0.4)

    def due(self, t: float) -> bool:
        return t - self._last >= self._every_s

    def add(self, t: float, points_w: np.ndarray) -> None:
        if self.due(t):
            self._last = t
            self._clouds.append(points_w)

    def find(
        self, t: float, T_w_c: np.ndarray, floor: tuple[np.ndarray, float]
    ) -> list[dict[str, Any]]:
        from semnav import _core
        from semnav.navigation import visible_objects

        if not self._clouds:
            return []
        nav = _core.NavigationMap(list(floor[0]), floor[1])
        nav.integrate(np.ascontiguousarray(np.concatenate(list(self._clouds))))
        objects = self.tracks.update(nav.objects(), t)
        seen = visible_objects(objects, T_w_c, self.camera, floor[0])
        wearer = WearerFrame.from_pose(T_w_c, floor[0])
        for o in seen:
            o["id"] = f"object-{o['track_id']}"
            o["bearing_deg"], o["distance"] = wearer.locate_object(o)
        return sorted(seen, key=lambda o: o["distance"])


def named_in_view(
    objects: list[dict[str, Any]],
    T_w_c: np.ndarray,
    camera: CameraConfig,
    floor_normal: np.ndarray,
) -> list[dict[str, Any]]:
    """The map's objects named by the network (source "labels": a pole, a car) that the pose
    sees, with guidance's id, bearing and distance to their nearest edge. Geometry objects
    come from the last second's depth instead (ObjectsInView)."""
    from semnav.navigation import visible_objects

    named = [o for o in objects if o.get("source") == "labels"]
    seen = visible_objects(named, T_w_c, camera, floor_normal)
    wearer = WearerFrame.from_pose(T_w_c, floor_normal)
    for o in seen:
        o["id"] = f"named-{o.get('track_id', o['id'])}"
        o["bearing_deg"], o["distance"] = wearer.locate_object(o)
    return seen


class GuidanceSession:
    """Guidance for one run. `submit` frames as they are tracked; `close` at the end writes
    guidance.wav (when speech is on) and returns the report's guidance section."""

    def __init__(
        self,
        camera: CameraConfig,
        phrases: PhraseTable,
        settings: GuideSettings | None = None,
        speech: Speech | None = None,
        speech_off: str | None = None,
        folder: Path | None = None,
        play_live: bool = False,
        use_earcon: bool = True,
        threaded: bool = True,
        motion: MotionSettings | None = None,
        corridor: CorridorSettings | None = None,
    ) -> None:
        self.camera = camera
        self.phrases = phrases
        self.speech = speech
        self.speech_off = speech_off
        self.folder = folder
        self.detector = CorridorDetector(camera, corridor)
        self.hazards = HazardTracker(self.detector.settings)
        self.motion = MotionTracker(motion)
        self.guide = Guide(phrases, settings)
        self.floor = FloorEstimate()
        self.objects = ObjectsInView(camera)
        # () -> the live map's objects; those the network named are said when in view.
        self.known_objects: Callable[[], list[dict[str, Any]]] | None = None
        self.voice = Voice()
        self.records: list[dict[str, Any]] = []
        self._earcon = earcon() if use_earcon and speech is not None else None
        self._player: LivePlayer | None = LivePlayer() if play_live and speech else None
        self._first_t: float | None = None
        self._last_t = 0.0
        self._start = time.perf_counter()
        self._transcript = (folder / "guidance.jsonl").open("w") if folder is not None else None
        self.notes: list[str] = []  # fallbacks the user should know of (printed, reported)
        self.dropped = 0
        self.frames = 0
        self.errors = 0  # frames whose guidance failed (each logged once; guidance goes on)
        self.speech_errors = 0  # sentences that could not be synthesized (timed, not heard)
        self._closed: dict[str, Any] | None = None
        self.failed: str | None = None
        self._queue: queue.Queue[GuidanceFrame | None] | None = None
        self._thread: threading.Thread | None = None
        self._stopping = threading.Event()
        if threaded:
            self._queue = queue.Queue(maxsize=3)
            self._thread = threading.Thread(target=self._loop, name="semnav-guide", daemon=True)
            self._thread.start()

    def submit(self, frame: GuidanceFrame) -> None:
        if self._queue is None:
            self.process(frame)
            return
        while True:
            try:
                self._queue.put_nowait(frame)
                return
            except queue.Full:
                try:
                    self._queue.get_nowait()
                    self.dropped += 1
                except queue.Empty:
                    pass

    def _loop(self) -> None:
        assert self._queue is not None
        while True:
            # Polled, not a bare get(): close() cannot always queue the end marker (the queue
            # full, this thread slow), so the stop flag ends the loop once the queue is empty.
            try:
                frame = self._queue.get(timeout=0.2)
            except queue.Empty:
                if self._stopping.is_set():
                    return
                continue
            if frame is None:
                return
            try:
                self.process(frame)
            except Exception as error:  # noqa: BLE001 - one bad frame must not end guidance
                self.errors += 1
                if self.failed is None:
                    self.failed = f"guidance failed at frame {frame.index} (and went on): {error}"
                    log.warning("%s", self.failed)

    def process(self, frame: GuidanceFrame) -> list[dict[str, Any]]:
        """One frame: update floor, motion and hazards, decide, speak. Returns its records."""
        self.frames += 1
        if self._first_t is None:
            self._first_t = frame.t
        self._last_t = frame.t
        wearer, hazards = None, []
        points_w = None
        if frame.T_w_c is not None and frame.depth is not None:
            points_w, depth = self.detector.cloud(frame.depth, frame.T_w_c)
            # The floor refit and the objects' memory take the reliable range only.
            if self.floor.due(frame.t) or self.objects.due(frame.t):
                near = points_w[depth < CLOUD_MAX_DEPTH_M]
                if len(near) > 100:
                    self.floor.update(frame.t, near, frame.T_w_c)
                if self.floor.floor is not None:
                    self.objects.add(frame.t, near)
        floor = self.floor.floor
        if frame.T_w_c is not None and floor is not None:
            wearer = WearerFrame.from_pose(frame.T_w_c, floor[0])
            if points_w is not None:
                seen = self.detector.detect(points_w, frame.T_w_c, floor)
                hazards = self.hazards.update(frame.t, seen, wearer)
        motion = self.motion.update(frame.t, wearer)
        T_w_c = frame.T_w_c

        def in_view() -> list[dict[str, Any]]:
            assert T_w_c is not None and floor is not None
            seen = self.objects.find(frame.t, T_w_c, floor)
            if self.known_objects is not None:
                seen += named_in_view(self.known_objects(), T_w_c, self.camera, floor[0])
            return sorted(seen, key=lambda o: o["distance"])

        assert self._first_t is not None
        free = self.voice.busy_until() <= frame.t - self._first_t
        decided = self.guide.step(frame.t, motion, hazards, in_view if wearer else None, free)
        return [self._speak(frame, u, may_cut=k == 0) for k, u in enumerate(decided)]

    def _speak(self, frame: GuidanceFrame, u: Utterance, may_cut: bool = True) -> dict[str, Any]:
        decided = time.perf_counter()
        audio = None
        if self.speech is not None:
            try:
                audio = self.speech.synthesize(u.text)
            except Exception as error:  # noqa: BLE001 - the sentence stays in the transcript
                self.speech_errors += 1
                log.warning("speech failed for %r: %s", u.text, error)
        if audio is not None:
            if u.priority == SAFETY and u.kind == "warning" and self._earcon is not None:
                audio = np.concatenate([self._earcon, audio])
            stereo = pan(audio, u.bearing_deg)
            samples = len(stereo)
        else:  # timed as if spoken, so the schedule is the same
            stereo = None
            samples = int((0.15 + len(u.text.split()) / WORDS_PER_SECOND) * SAMPLE_RATE)
        ready = time.perf_counter()
        assert self._first_t is not None
        at = frame.t - self._first_t + (ready - frame.arrival)
        clip, interrupted = self.voice.place(
            at, samples, u.priority, stereo, u.object_ids, u.distance_m, may_cut
        )
        if clip is not None and self._player is not None and stereo is not None:
            self._player.play(stereo, u.priority, cut=interrupted)
        record = {
            "frame": frame.index,
            **u.record(),
            "decided_at_s": round(decided - self._start, 4),
            "spoken_at_s": round(ready - self._start, 4),
            "timeline_s": None if clip is None else round(clip.start_s, 3),
            "duration_s": round(samples / SAMPLE_RATE, 3),
            # Frame arrival to audio ready to start (the voice free), and then how long it
            # waited for the voice (behind a nearer warning, say).
            "latency_ms": round((ready - frame.arrival) * 1e3, 1),
            "waited_ms": None if clip is None else round((clip.start_s - at) * 1e3, 1),
            "dropped": clip is None,
            "cut_previous": interrupted,
        }
        self.records.append(record)
        if self._transcript is not None:
            self._transcript.write(json.dumps(record, ensure_ascii=False) + "\n")
            self._transcript.flush()
        return record

    def close(self) -> dict[str, Any]:
        """Writes guidance.wav and returns the report's section; a second call returns the
        first one's result (the pipeline also closes on the way out of an error)."""
        if self._closed is not None:
            return self._closed
        stuck = False
        if self._thread is not None and self._queue is not None:
            self._stopping.set()  # the frames still queued are spoken first
            try:
                self._queue.put(None, timeout=1.0)
            except queue.Full:
                pass
            stuck = not join_or_leave(self._thread, "guidance")
        if self._player is not None:
            self._player.close()
        if self._transcript is not None and not stuck:  # a stuck worker may still write to it
            self._transcript.close()
        outputs = ["guidance.jsonl"] if self.folder is not None else []
        wav_s = None
        if self.folder is not None and self.speech is not None:
            duration = self._last_t - (self._first_t or 0.0)
            wav_s = write_wav(self.folder / "guidance.wav", self.voice.clips, duration)
            outputs.append("guidance.wav")
        self._closed = self.summary(outputs, wav_s)
        return self._closed

    def summary(self, outputs: list[str] | None = None, wav_s: float | None = None) -> dict:
        said = [r for r in self.records if not r["dropped"]]
        safety = [r for r in said if r["priority"] == "safety"]
        latency = [r["latency_ms"] for r in safety]
        started = [r["latency_ms"] + r["waited_ms"] for r in safety]
        by_kind: dict[str, int] = {}
        for r in said:
            by_kind[r["kind"]] = by_kind.get(r["kind"], 0) + 1
        return {
            "enabled": True,
            "speech": self.speech.name if self.speech is not None else None,
            "speech_off": self.speech_off,
            "language": self.phrases.language,
            "verbosity": self.guide.settings.verbosity,
            "units": self.guide.settings.units,
            "frames": self.frames,
            "frames_dropped": self.dropped,
            "sentences": len(said),
            "sentences_dropped": len(self.records) - len(said),
            "by_kind": by_kind,
            "safety_latency_ms": _stats(latency),
            "safety_start_after_ms": _stats(started),  # waiting for the voice included
            "floor_found": self.floor.floor is not None,
            "failed": self.failed,
            "frames_failed": self.errors,
            "speech_errors": self.speech_errors,
            "notes": self.notes,
            "wav_s": wav_s,
            "outputs": outputs or [],
        }


def _stats(values: list[float]) -> dict[str, float] | None:
    if not values:
        return None
    return {"median": float(np.median(values)), "p95": float(np.percentile(values, 95))}


def open_guidance(
    settings: Any,
    camera: CameraConfig,
    folder: Path | None,
    live: bool = False,
    threaded: bool = True,
) -> GuidanceSession:
    """The session for config.guidance. What cannot be had falls back with a warning that
    says why, never silently: an unknown language -> English; a missing speech engine or voice
    -> text only (guidance.jsonl); no sound card -> guidance.wav only."""
    from semnav.errors import ConfigError
    from semnav.guidance.phrases import load_phrases
    from semnav.guidance.speech import open_speech, sound_card

    notes = []
    try:
        phrases = load_phrases(settings.language)
    except ConfigError as error:
        notes.append(f"{error}; speaking English")
        phrases = load_phrases("en")
    speech, speech_off = open_speech(settings.speak, phrases.language, phrases.espeak_voice)
    if speech_off and settings.speak != "none":
        notes.append(f"speech: {speech_off}")
    play = False
    if live and speech is not None and settings.speak in ("espeak", "piper"):
        no_card = sound_card()
        if no_card:
            notes.append(f"speech: {no_card}; sentences go to guidance.wav only")
        play = no_card is None
    for note in notes:
        log.warning("%s", note)
    guide = GuideSettings(
        verbosity=settings.verbosity,
        units=settings.units,
        clock=settings.clock,
        walking_gap_s=settings.walking_gap_s,
        object_repeat_s=settings.object_repeat_s,
    )
    corridor = CorridorSettings(
        half_width=settings.corridor_width / 2, ahead=settings.corridor_ahead
    )
    session = GuidanceSession(
        camera,
        phrases,
        guide,
        speech,
        speech_off,
        folder,
        play_live=play,
        use_earcon=settings.earcon,
        threaded=threaded,
        motion=MotionSettings(still_hold_s=settings.still_hold_s),
        corridor=corridor,
    )
    session.notes = notes
    return session
