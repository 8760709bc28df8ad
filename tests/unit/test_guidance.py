"""Guidance: phrases, motion state, the wearer's frame, corridor hazards on scripted scenes
(benchmarks/guidance_scenes.py), the policy, the voice timeline, speech, ask, and the CLI."""

from __future__ import annotations

import json
import shutil
import sys
import time
import wave
from pathlib import Path

import numpy as np
import pytest

from semnav.errors import ConfigError, SourceError
from semnav.guidance import Guide, GuideSettings, ask, load_phrases
from semnav.guidance.announcer import OBJECT, SAFETY
from semnav.guidance.hazards import Hazard
from semnav.guidance.motion import STILL, TURNING, UNKNOWN, WALKING, Motion, MotionTracker
from semnav.guidance.speech import (
    SAMPLE_RATE,
    EspeakSpeech,
    SpeechUnavailable,
    Voice,
    open_speech,
    pan,
)
from semnav.wearer import WearerFrame, clock_hour
from tests.unit.test_bad_input import cli, sample_copy

sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "benchmarks"))
import guidance_scenes  # noqa: E402

UP = np.array([0.0, 0.0, 1.0])
needs_espeak = pytest.mark.skipif(shutil.which("espeak-ng") is None, reason="no espeak-ng")


def pose(x: float, y: float = 0.0, yaw_deg: float = 0.0, z: float = 1.3) -> np.ndarray:
    """A level camera at (x, y, z) facing +x rotated by yaw (world z up, left +y)."""
    yaw = np.radians(yaw_deg)
    f = np.array([np.cos(yaw), np.sin(yaw), 0.0])
    right = np.cross(f, UP)
    T = np.eye(4)
    T[:3, :3] = np.stack([right, np.cross(f, right), f], axis=1)
    T[:3, 3] = [x, y, z]
    return T


# --- phrases and the wearer's frame ---------------------------------------------------------


def test_directions_clock_and_distances_come_from_the_table():
    en = load_phrases("en")
    assert [en.direction(b) for b in (0, -30, 45, -90, 100, -150, 170)] == [
        "ahead",
        "front-left",
        "front-right",
        "left",
        "right",
        "behind left",
        "behind",
    ]
    assert [clock_hour(b) for b in (0, 90, -60, 180, -179)] == [12, 3, 10, 6, 6]
    assert en.distance(0.52) == "0.5 metres" and en.distance(1.0) == "1 metre"
    assert en.distance(4.2) == "4 metres" and en.distance(0.01) == "0.1 metres"
    assert en.distance(2.0, "feet") == "7 feet" and en.distance(0.3, "steps") == "1 step"
    de = load_phrases("de")
    assert de.distance(1.5) == "1,5 Meter" and de.direction(-30) == "vorne links"
    assert en.say("object", name="seat", direction="ahead", distance="1 metre") == (
        "seat, ahead, 1 metre"
    )


def test_questions_find_the_map_kind_by_its_synonyms():
    en = load_phrases("en")
    assert en.kinds_asked("Where is the door?") == (["doorway"], "door")
    assert en.kinds_asked("any chairs here") == (["seat"], "chair")
    assert en.kinds_asked("find the kitchen counter")[0] == ["table-height surface"]
    assert sorted(en.kinds_asked("where are the stairs")[0]) == [
        "stairs down",
        "stairs up",
        "steps down",
    ]
    assert en.things_asked("is there a table or a chair?") == [
        ("table", ["table-height surface"]),
        ("chair", ["seat"]),
    ]
    assert en.things_asked("where can I sit") == [("sit", ["seat"])]
    assert sorted(en.kinds_asked("is there a step")[0]) == ["step up", "steps down"]
    de = load_phrases("de")
    assert de.things_asked("gibt es Treppen?")[0][0] == "treppe"  # a German plural ending
    assert de.things_asked("wo sind Stühle")[0][1] == ["seat"]
    assert en.kinds_asked("the way downstairs")[0] == ["stairs down"]
    assert en.kinds_asked("hello") == ([], None)


def test_a_kind_without_a_phrase_is_said_by_its_name_and_logged(caplog):
    en = load_phrases("en")
    assert en.name("fire_hydrant") == "fire hydrant"
    assert "no phrase in the en table" in caplog.text


def test_unknown_language_and_broken_tables_are_refused_by_name(tmp_path: Path):
    with pytest.raises(ConfigError, match="no phrase table for language 'xx'.*shipped: de, en"):
        load_phrases("xx")
    broken = tmp_path / "t.yaml"
    text = (Path(__file__).resolve().parents[2] / "configs/guidance/en.yaml").read_text()
    broken.write_text(text.replace('  path_clear: "path clear"\n', ""))
    with pytest.raises(ConfigError, match="templates: missing path_clear"):
        load_phrases(broken)


def test_wearer_frame_bearing_is_on_the_floor_and_negative_left():
    T = pose(0.0, 0.0, 0.0)
    T[:3, :3] = T[:3, :3] @ np.array(  # tilted 30 degrees down: heading stays +x
        [[1, 0, 0], [0, np.cos(0.52), -np.sin(0.52)], [0, np.sin(0.52), np.cos(0.52)]]
    )
    wearer = WearerFrame.from_pose(T, UP)
    assert np.allclose(wearer.forward, [1, 0, 0], atol=1e-6)
    bearing, distance = wearer.bearing_distance(np.array([1.0, 1.0, 0.0]))  # +y is left
    assert bearing == pytest.approx(-45.0) and distance == pytest.approx(np.sqrt(2))


# --- motion state ---------------------------------------------------------------------------


def motion_run(positions, yaws, fps=30.0, jitter=0.0, seed=0):
    rng = np.random.default_rng(seed)
    tracker, states = MotionTracker(), []
    for i, (p, yaw) in enumerate(zip(positions, yaws)):
        T = pose(p + rng.normal(0, jitter), rng.normal(0, jitter), yaw)
        states.append(tracker.update(i / fps, WearerFrame.from_pose(T, UP)).state)
    return states


def test_standing_with_jitter_is_still_after_the_hold_and_walking_is_walking():
    n = 90
    states = motion_run(np.zeros(n), np.zeros(n), jitter=0.004)
    assert states[-1] == STILL and STILL not in states[:30]  # 1 s hold
    states = motion_run(np.arange(n) / 30.0, np.zeros(n), jitter=0.004)
    assert states[20:] == [WALKING] * (n - 20)


def test_turning_on_the_spot_and_lost_tracking():
    n = 60
    states = motion_run(np.zeros(n), np.arange(n) * 2.0)  # 60 degrees/s
    assert states[-1] == TURNING
    tracker = MotionTracker()
    assert tracker.update(0.0, None).state == UNKNOWN


# --- scripted scenes: hazards and standing-still announcements -------------------------------


@pytest.mark.parametrize("name", ["box ahead", "overhang", "step down"])
def test_every_corridor_hazard_is_announced_in_time_and_in_the_right_place(name):
    scene = next(s for s in guidance_scenes.scenes() if s.name == name)
    result = guidance_scenes.score(scene, guidance_scenes.run_scene(scene))
    for check in result["checks"]:
        assert check["announced"], result
        assert check["before_1m"] and check["direction_ok"], result
        assert check["distance_error_m"] <= 0.25, result
    assert result["false_warnings"] == 0, result["sentences"]  # the side box: never
    assert result["objects_said_while_walking"] == 0
    assert result["non_safety_min_gap_s"] >= 3.0


def test_standing_before_two_objects_names_them_nearest_first():
    scene = next(s for s in guidance_scenes.scenes() if s.name == "two objects")
    result = guidance_scenes.score(scene, guidance_scenes.run_scene(scene))
    assert result["nearest_first"], result
    assert all(c["direction_ok"] and c["distance_error_m"] <= 0.25 for c in result["checks"])
    assert result["sentences"] == [
        "obstacle, front-right, 1.3 metres",
        "seat, front-left, 1.9 metres",
    ]


# --- the policy -----------------------------------------------------------------------------


def walking(t: float, speed: float = 1.0) -> Motion:
    return Motion(WALKING, speed, speed, 0.0, 0.0)


def hazard(distance: float, id: int = 0, kind: str = "obstacle") -> Hazard:
    return Hazard(kind, np.zeros(3), distance, 0.0, (0.1, 0.5), id=id, seen=2)


def test_a_hazard_is_said_again_only_when_clearly_closer_and_path_clear_once():
    guide = Guide(load_phrases("en"))
    said = []
    for i in range(200):  # 1 m/s towards a box 2.5 m ahead, then it is gone
        t = i / 30
        d = 2.5 - t
        hazards = [hazard(d)] if d > 0.5 else []
        said += [(round(t, 2), u.kind, u.text) for u in guide.step(t, walking(t), hazards)]
    kinds = [k for _, k, _ in said]
    assert kinds == ["warning", "warning", "path clear"], said
    assert said[0][2] == "obstacle, ahead, 2.5 metres"
    # Closer than 0.6 x 2.5 m after 1 s, but said again only 1.5 s after the first: at 1 m.
    assert said[1][2] == "obstacle, ahead, 1 metre"


def test_quiet_says_only_safety_and_chatty_uses_the_clock():
    objects = [{"id": "a", "kind": "seat", "distance": 1.0, "bearing_deg": -60.0}]
    still = Motion(STILL, 0.0, 0.0, 0.0, 0.0)
    quiet = Guide(load_phrases("en"), GuideSettings(verbosity="quiet"))
    assert quiet.step(0.0, still, [], lambda: objects) == []
    chatty = Guide(load_phrases("en"), GuideSettings(verbosity="chatty"))
    assert [u.text for u in chatty.step(0.0, still, [], lambda: objects)] == [
        "seat at 10 o'clock, 1 metre"
    ]


def test_tracking_lost_is_said_once_and_recovery_too():
    guide = Guide(load_phrases("en"))
    texts = []
    for i in range(90):
        t = i / 30
        state = WALKING if i < 20 or i >= 70 else UNKNOWN
        since = 20 / 30 if state == UNKNOWN else 0.0
        texts += [u.text for u in guide.step(t, Motion(state, 1.0, 1.0, 0.0, since), [])]
    assert texts == ["position lost, guidance paused", "position found, guidance on"]


def test_voice_a_warning_cuts_an_object_short_and_stale_sentences_drop():
    voice = Voice()
    second = SAMPLE_RATE
    voice.place(0.0, 3 * second, OBJECT)
    clip, cut = voice.place(1.0, second, SAFETY)
    assert cut and clip.start_s == 1.0 and voice.clips[0].end_s == pytest.approx(1.0)
    clip, cut = voice.place(1.5, second, SAFETY)  # another warning waits its turn
    assert not cut and clip.start_s == pytest.approx(2.0)
    voice.place(2.0, 10 * second, SAFETY)
    dropped, _ = voice.place(3.0, second, OBJECT)  # would wait > 6 s
    assert dropped is None


# --- speech ---------------------------------------------------------------------------------


def test_panning_puts_the_sound_where_the_thing_is():
    tone = np.ones(100, np.float32)
    left, right = pan(tone, -90.0), pan(tone, 45.0)
    assert left[:, 1].max() < 1e-6 and left[:, 0].min() > 0.99
    assert right[:, 1].mean() > right[:, 0].mean() > 0
    centre = pan(tone, 0.0)
    assert np.allclose(centre[:, 0], centre[:, 1]) and np.allclose((centre**2).sum(1), 1.0)


def test_missing_engine_falls_back_to_text_and_says_why(monkeypatch):
    monkeypatch.setattr(shutil, "which", lambda name: None)
    speech, why = open_speech("espeak", "en", "en-us")
    assert speech is None and "espeak-ng is not installed" in why and "text only" in why
    speech, why = open_speech("none", "en", "en-us")
    assert speech is None and "--speak none" in why
    with pytest.raises(SpeechUnavailable, match="does not speak 'de'"):
        from semnav.guidance.speech import PiperSpeech

        PiperSpeech("de")


@needs_espeak
def test_espeak_speaks_and_an_unknown_voice_is_named():
    audio = EspeakSpeech().synthesize("obstacle, ahead, 1 metre")
    assert 0.5 < len(audio) / SAMPLE_RATE < 3.0 and np.abs(audio).max() > 0.1
    with pytest.raises(SpeechUnavailable, match="no voice 'zz-nope'"):
        EspeakSpeech("zz-nope")


@needs_espeak
def test_guidance_wav_has_speech_where_the_transcript_says_and_silence_elsewhere(tmp_path):
    from semnav.guidance import GuidanceFrame, GuidanceSession

    scene = next(s for s in guidance_scenes.scenes() if s.name == "box ahead")
    session = GuidanceSession(
        guidance_scenes.camera(),
        load_phrases("en"),
        speech=EspeakSpeech(),
        folder=tmp_path,
        threaded=False,
    )
    for i in range(int(scene.duration_s * 30)):
        T = scene.pose(i / 30)
        arrival = time.perf_counter()  # as the pipeline stamps frames
        session.submit(GuidanceFrame(i, i / 30, arrival, T, guidance_scenes.depth_frame(scene, T)))
    summary = session.close()
    assert summary["outputs"] == ["guidance.jsonl", "guidance.wav"]
    records = [json.loads(x) for x in (tmp_path / "guidance.jsonl").read_text().splitlines()]
    with wave.open(str(tmp_path / "guidance.wav")) as w:
        assert (w.getnchannels(), w.getframerate()) == (2, SAMPLE_RATE)
        pcm = np.frombuffer(w.readframes(w.getnframes()), "<i2").reshape(-1, 2)
    assert len(pcm) / SAMPLE_RATE >= scene.duration_s - 0.1
    loud = np.abs(pcm).max(axis=1) > 300
    spoken = np.zeros(len(pcm), bool)
    for r in records:
        start = int(r["timeline_s"] * SAMPLE_RATE)
        spoken[start : start + int(r["duration_s"] * SAMPLE_RATE)] = True
        assert loud[start : start + int(0.3 * SAMPLE_RATE)].any()  # the earcon, then speech
    assert not loud[~spoken].any() and loud[spoken].mean() > 0.3


# --- ask the map ----------------------------------------------------------------------------


def write_run(folder: Path, objects: list[dict]) -> Path:
    folder.mkdir()
    (folder / "objects.json").write_text(
        json.dumps({"floor": {"normal": [0, 0, 1], "d": 0.0}, "objects": objects})
    )
    # The last pose: at the origin, 1.3 m up, facing +x (camera z), level.
    (folder / "trajectory.txt").write_text(
        "1.0 0 0 1.3 0.5 -0.5 0.5 -0.5\n2.0 0 0 1.3 0.5 -0.5 0.5 -0.5\n"
    )
    return folder


def test_ask_answers_with_distance_and_clock_or_says_it_is_not_there(tmp_path: Path):
    # A door in a wall along +x, its middle 60 degrees right (2 o'clock), its near edge 3.6 m.
    door = {"id": 1, "class": "doorway", "centroid": [2.0, -3.46, 1.0]}
    door |= {"extent": [0.9, 0.1, 2.0], "axis": [0.0, 1.0, 0.0]}
    run = write_run(tmp_path / "run", [door])
    answer = ask(run, "where is the door?")
    assert answer.text == "doorway, 3.5 metres, at 2 o'clock", answer.objects
    assert ask(run, "where is a chair").text == "no seat in the map"  # the map's word for it
    assert ask(run, "good morning").text.startswith("I can look for: door")
    with pytest.raises(SourceError, match="no objects.json"):
        ask(tmp_path, "where is the door")
    # objects.json given itself: the run's last pose beside it still counts.
    assert ask(run / "objects.json", "where is the door?").text == answer.text
    # A run that made no navigation map says why, from its report.
    failed = tmp_path / "failed"
    failed.mkdir()
    (failed / "report.json").write_text(
        json.dumps({"navigation": {"enabled": False, "reason": "no floor found in 9 depth points"}})
    )
    with pytest.raises(SourceError, match=r"no navigation map \(no floor found in 9 depth"):
        ask(failed, "where is the door")


def test_what_is_around_names_the_nearest_of_each_kind_whatever_it_is(tmp_path: Path):
    def box(i: int, kind: str, x: float, y: float) -> dict:
        return {"id": i, "class": kind, "centroid": [x, y, 0.4], "extent": [0.4, 0.4, 0.8]} | {
            "axis": [1.0, 0.0, 0.0]
        }

    door = {"id": 1, "class": "doorway", "centroid": [2.0, -3.46, 1.0]}
    door |= {"extent": [0.9, 0.1, 2.0], "axis": [0.0, 1.0, 0.0]}
    seat = box(2, "seat", 0.8, 0.3)  # footprint's nearest point 0.6 m away; 11 o'clock
    far = box(3, "obstacle", 8.0, 0.0)  # 7.8 m: not around
    run = write_run(tmp_path / "run", [far, door, seat])
    answer = ask(run, "What is around me?")
    assert answer.text == (
        "around you: seat, 0.6 metres, at 11 o'clock; doorway, 3.5 metres, at 2 o'clock"
    )
    assert [o["id"] for o in answer.objects] == [2, 1] and answer.kind is None
    assert ask(run, "anything nearby").text == answer.text
    assert ask(run, "is there a chair near me").text == "seat, 0.6 metres, at 11 o'clock"
    assert ask(run, "is there something near me?").text == answer.text  # not one kind
    assert ask(run, "what things are around me").text == answer.text
    assert ask(run, "is there something?").text == answer.text  # whatever is there
    # "obstacle" asks for all that stands in the way (the seat), the far box too.
    assert ask(run, "any obstacles?").text == (
        "seat, 0.6 metres, at 11 o'clock; obstacle, 8 metres, at 12 o'clock"
    )
    # Ahead: only what is before the body (the door at 2 o'clock is 60 degrees off).
    assert ask(run, "what's in front of me?").text == "ahead: seat, 0.6 metres, at 11 o'clock"
    assert ask(run, "ist etwas vor mir?", load_phrases("de")).text == (
        "vor Ihnen: Sitz, 0,6 Meter, auf 11 Uhr"
    )
    # Two things in one question: each answered, in the question's order.
    assert ask(run, "is there a door or a chair?").text == (
        "doorway, 3.5 metres, at 2 o'clock; seat, 0.6 metres, at 11 o'clock"
    )
    assert ask(run, "wo ist ein Fenster oder eine Tür", load_phrases("de")).text == (
        "Durchgang, 3,5 Meter, auf 2 Uhr"
    )
    assert ask(run, "was ist hier?", load_phrases("de")).objects == answer.objects
    assert ask(run, "hello").text.endswith("or ask what is around")
    de = ask(run, "was ist um mich herum?", load_phrases("de"))
    assert de.text.startswith("um Sie herum: Sitz, 0,6 Meter, auf 11 Uhr; ")
    # The nearest of each kind, at most four kinds, nearest first; nothing near; no pose.
    kinds = ["obstacle", "seat", "obstacle", "overhang", "drop-off", "low ceiling"]
    many = [box(10 + i, kind, 1.0 + 0.5 * i, 0.0) for i, kind in enumerate(kinds)]
    assert [o["id"] for o in ask(write_run(tmp_path / "m", many), "around").objects] == [
        10,
        11,
        13,
        14,
    ]
    # A phrase table written before this question still loads (the English words, a warning).
    text = (Path(__file__).resolve().parents[2] / "configs/guidance/en.yaml").read_text()
    older = tmp_path / "older.yaml"
    older.write_text(
        "\n".join(
            line
            for line in text.splitlines()
            if not line.startswith(("around:", "anything:", "  around:", "  nothing_around:",
                                    "  position_unknown:"))
        )
    )  # fmt: skip
    assert ask(run, "what is around me?", load_phrases(older)).text == answer.text
    lonely = write_run(tmp_path / "far", [far])
    assert ask(lonely, "what is around").text == "nothing in the map within 5 metres"
    # A live run's trajectory.txt may end in a line being written: the last whole one counts.
    with (run / "trajectory.txt").open("a") as f:
        f.write("3.0 5 5 1.3 0.5 -0.5")
    assert ask(run, "what is around me?").text == answer.text
    (lonely / "trajectory.txt").write_text("")
    assert ask(lonely, "what is around").text == "the last position is unknown"


# --- the CLI --------------------------------------------------------------------------------


def test_run_writes_the_transcript_and_bad_options_are_named(tmp_path: Path):
    seq = sample_copy(tmp_path / "seq", 40)
    result = cli("run", seq, "--out", tmp_path / "o", "--no-segment", "--speak", "none")
    assert result.exit_code == 0, result.output
    assert "guidance (text only, normal)" in result.output
    report = json.loads((tmp_path / "o" / "report.json").read_text())
    assert report["guidance"]["floor_found"] and report["guidance"]["frames"] >= 39
    assert report["guidance"]["speech_off"] == "speech off (--speak none): guidance.jsonl only"
    assert (tmp_path / "o" / "guidance.jsonl").is_file()
    assert not (tmp_path / "o" / "guidance.wav").exists()
    result = cli("run", seq, "--out", tmp_path / "b", "--verbosity", "loud")
    assert result.exit_code == 2 and "--verbosity loud" in result.output
    result = cli(
        "run", seq, "--out", tmp_path / "c", "--no-segment", "--speak", "none", "--language", "xx"
    )
    assert result.exit_code == 0 and "no phrase table for language 'xx'" in result.output
    result = cli("run", seq, "--out", tmp_path / "d", "--no-segment", "--no-guidance")
    assert "guidance: guidance.enabled is off" in result.output
    result = cli("ask", tmp_path / "o", "where is the table?")
    assert result.exit_code == 0 and (
        "table-height surface" in result.output or "no table in the map" in result.output
    )


def test_a_cut_stops_what_plays_and_drops_what_waits_but_one_decision_keeps_its_order():
    voice = Voice()
    second = SAMPLE_RATE
    voice.place(0.0, 2 * second, SAFETY, distance=2.0)
    voice.place(0.1, 2 * second, SAFETY, distance=1.9, may_cut=False)  # same decision: waits
    assert voice.clips[1].start_s == pytest.approx(2.0)
    _, cut = voice.place(0.5, second, SAFETY, distance=1.0)  # a nearer hazard, later
    assert cut and voice.clips[0].end_s == pytest.approx(0.5) and voice.clips[1].samples == 0


def test_slow_walk_after_standing_is_walking_so_warnings_stay_on():
    n = 150
    x = np.concatenate([np.zeros(60), np.arange(n - 60) * 0.25 / 30])  # stand, then 0.25 m/s
    states = motion_run(x, np.zeros(n))
    assert states[59] == STILL and states[-1] == WALKING


def test_a_failing_speech_engine_keeps_the_sentence_and_goes_on(tmp_path):
    from semnav.guidance import GuidanceFrame, GuidanceSession

    class Broken:
        name, sample_rate = "broken", SAMPLE_RATE

        def synthesize(self, text):
            raise RuntimeError("engine crashed")

    scene = next(s for s in guidance_scenes.scenes() if s.name == "box ahead")
    session = GuidanceSession(guidance_scenes.camera(), load_phrases("en"), speech=Broken())
    for i in range(int(scene.duration_s * 30)):
        T = scene.pose(i / 30)
        arrival = time.perf_counter()  # as the pipeline stamps frames
        session.submit(GuidanceFrame(i, i / 30, arrival, T, guidance_scenes.depth_frame(scene, T)))
    summary = session.close()
    assert summary["speech_errors"] == 2 and summary["sentences"] == 2
    assert summary["frames_failed"] == 0


def test_wav_of_an_absurd_timeline_is_bounded(tmp_path: Path, monkeypatch):
    """Timestamps of 1e308 s (a corrupt list file) must not ask for an infinite WAV."""
    from semnav.guidance import speech

    monkeypatch.setattr(speech, "MAX_WAV_S", 2.0)
    assert speech.write_wav(tmp_path / "a.wav", [], float("inf")) == 0.0
    assert speech.write_wav(tmp_path / "b.wav", [], 1e308) == 2.0


def test_objects_the_network_named_are_located_when_in_view():
    from semnav.config import CameraConfig
    from semnav.guidance.session import named_in_view

    camera = CameraConfig(width=640, height=480, fx=500, fy=500, cx=320, cy=240)
    T = np.eye(4)  # world z up; the camera 1.3 m high looks along +x
    T[:3, :3], T[:3, 3] = np.array([[0, 0, 1.0], [-1.0, 0, 0], [0, -1.0, 0]]), [0, 0, 1.3]
    pole = {"id": 3, "track_id": 7, "kind": "pole", "source": "labels", "centroid": [3.0, 0.0, 1.5],
            "axis": [1.0, 0, 0], "extent": [0.1, 0.1, 3.0]}  # fmt: skip
    box = {**pole, "id": 4, "kind": "obstacle", "source": "geometry"}
    behind = {**pole, "id": 5, "track_id": 8, "centroid": [-3.0, 0.0, 1.5]}
    seen = named_in_view([pole, box, behind], T, camera, np.array([0, 0, 1.0]))
    assert [o["id"] for o in seen] == ["named-7"]  # geometry comes from depth; behind unseen
    assert seen[0]["distance"] == pytest.approx(2.95) and abs(seen[0]["bearing_deg"]) < 1
