"""Guidance on scripted scenes with known answers.

Rendered depth (640x480, 30 Hz, the true poses with walking bob and sway) of four scenes,
world z up, the wearer's heading +x, left +y:
- box ahead: walking at 1 m/s towards a 0.5 m box; a second box 1 m to the side
  (outside the 0.6 m corridor: it must not be announced while walking);
- overhang: walking under a shelf at 1.45-1.55 m with nothing under it (a cane misses it);
- step down: walking towards the floor's edge, 0.25 m down;
- two objects: standing before a box front-right and a bench front-left.
Scored: each hazard announced before it is within 1 m, direction right, spoken distance within
0.25 m of the truth at that frame; nothing for out-of-corridor objects while walking; standing
announcements nearest first; at most one non-safety sentence per 3 s while walking; latency
from frame arrival to the start of a safety warning's audio with the espeak-ng backend (no
sound card here: "start" is the audio handed to the output). Writes
benchmarks/results/guidance_scenes.md.

    .venv/bin/python benchmarks/guidance_scenes.py [--speak espeak|none] [--repeats 5]
"""

from __future__ import annotations

import argparse
import datetime
import re
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from navigation_room import FOCAL, HEIGHT, WIDTH, Box, leg_boxes, render  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
FPS = 30.0
FLOOR = Box((-2.0, -3.0, -0.1), (9.0, 3.0, 0.0), "floor")


@dataclass
class Expected:
    kind: str  # what must be said: a hazard kind or an object kind
    near_x: float  # the x of its nearest face (along the walk)
    y: float  # its lateral centre
    direction: str


@dataclass
class Scene:
    name: str
    boxes: list[Box]
    speed: float  # m/s along +x; 0: standing
    start_x: float
    duration_s: float
    height: float = 1.3
    tilt_deg: float = 15.0
    expected: list[Expected] = field(default_factory=list)
    outside: list[str] = field(default_factory=list)  # must not be announced (object kinds)

    def pose(self, t: float) -> np.ndarray:
        """Walking bob (2 cm at 2 Hz) and sway (3 degrees at 1 Hz); standing: 3 mm jitter."""
        rng = np.random.default_rng(int(t * 1000))
        if self.speed > 0:
            x = self.start_x + self.speed * t
            z = self.height + 0.02 * np.sin(2 * np.pi * 2 * t)
            yaw = np.radians(3.0) * np.sin(2 * np.pi * 1 * t)
        else:
            x = self.start_x + rng.normal(0, 0.003)
            z = self.height + rng.normal(0, 0.003)
            yaw = np.radians(rng.normal(0, 0.3))
        tilt = np.radians(self.tilt_deg)
        f = np.array([np.cos(tilt) * np.cos(yaw), np.cos(tilt) * np.sin(yaw), -np.sin(tilt)])
        right = np.cross(f, [0, 0, 1.0])
        right /= np.linalg.norm(right)
        down = np.cross(f, right)
        T = np.eye(4)
        T[:3, :3] = np.stack([right, down, f], axis=1)
        T[:3, 3] = [x, 0.0, z]
        return T


def scenes() -> list[Scene]:
    side_box = Box((2.4, 0.9, 0.0), (2.8, 1.3, 0.6), "obstacle")  # 0.9 m left of the path
    return [
        Scene(
            "box ahead",
            [FLOOR, Box((4.0, -0.25, 0.0), (4.4, 0.25, 0.5), "obstacle"), side_box],
            1.0,
            0.0,
            3.4,
            expected=[Expected("obstacle", 4.0, 0.0, "ahead")],
            outside=["obstacle-side"],
        ),
        Scene(
            "overhang",
            [FLOOR, Box((4.0, -0.5, 1.45), (4.4, 0.5, 1.55), "overhang"), side_box],
            1.0,
            0.0,
            4.6,
            expected=[Expected("overhang", 4.0, 0.0, "ahead")],
            outside=["obstacle-side"],
        ),
        Scene(
            "step down",
            [
                Box((-2.0, -3.0, -0.1), (4.0, 3.0, 0.0), "floor"),
                Box((4.0, -3.0, -0.35), (9.0, 3.0, -0.25), "drop-off"),
                side_box,
            ],
            1.0,
            0.0,
            3.3,
            expected=[Expected("drop-off", 4.0, 0.0, "ahead")],
            outside=["obstacle-side"],
        ),
        Scene(
            "two objects",
            [
                FLOOR,
                Box((1.2, -0.9, 0.0), (1.6, -0.5, 0.3), "obstacle"),  # front-right
                Box((1.8, 0.7, 0.42), (2.6, 1.1, 0.46), "obstacle"),  # bench, front-left
                *leg_boxes(1.8, 2.6, 0.7, 1.1, 0.42),
            ],
            0.0,
            0.0,
            6.0,
            tilt_deg=25.0,
            expected=[
                Expected("obstacle", 1.2, -0.7, "front-right"),
                Expected("seat", 1.8, 0.9, "front-left"),
            ],
        ),
    ]


def depth_frame(scene: Scene, T: np.ndarray, step: int = 4) -> np.ndarray:
    """Depth rendered at every `step`th pixel (the ones guidance reads) and repeated into the
    full 640x480 image (16 times faster than every pixel)."""
    depth, _ = render(T[:3, :3], T[:3, 3], step, scene.boxes)
    depth = np.repeat(np.repeat(depth, step, axis=0), step, axis=1).astype(np.float32)
    depth[~np.isfinite(depth) | (depth > 8.0)] = 0.0
    return depth


def camera():
    from semnav.config import CameraConfig

    return CameraConfig(width=WIDTH, height=HEIGHT, fx=FOCAL, fy=FOCAL, cx=WIDTH / 2, cy=HEIGHT / 2)


def run_scene(scene: Scene, speech=None, threaded: bool = False) -> list[dict]:
    """The scene's guidance records, each with the true distance of what it named."""
    from semnav.guidance import GuidanceFrame, GuidanceSession, load_phrases

    session = GuidanceSession(camera(), load_phrases("en"), speech=speech, threaded=threaded)
    frames = int(scene.duration_s * FPS)
    truth = {}
    for i in range(frames):
        t = i / FPS
        T = scene.pose(t)
        depth = depth_frame(scene, T)
        truth[i] = T[:3, 3].copy()
        session.submit(GuidanceFrame(i, t, time.perf_counter(), T, depth))
    session.close()
    for r in session.records:
        r["camera_x"] = float(truth[r["frame"]][0])
    return session.records


def spoken_distance(text: str) -> float | None:
    m = re.search(r"(\d+(?:\.\d+)?) metre", text)
    return float(m.group(1)) if m else None


def score(scene: Scene, records: list[dict]) -> dict:
    said = [r for r in records if not r["dropped"]]
    out = {"scene": scene.name, "sentences": [r["text"] for r in said], "checks": []}
    if scene.speed > 0:
        for e in scene.expected:
            name = _spoken(e.kind)
            hits = [r for r in said if r["kind"] == "warning" and r["text"].startswith(name)]
            first = hits[0] if hits else None
            truth = e.near_x - first["camera_x"] if first else None
            spoken = spoken_distance(first["text"]) if first else None
            out["checks"].append(
                {
                    "what": e.kind,
                    "announced": first is not None,
                    "at_m": truth,
                    "before_1m": truth is not None and truth > 1.0,
                    "direction_ok": first is not None and f", {e.direction}," in first["text"],
                    "distance_error_m": None if spoken is None else abs(spoken - truth),
                    "latency_ms": first["latency_ms"] if first else None,
                }
            )
        wrong = [
            r
            for r in said
            if r["kind"] == "warning"
            and not any(r["text"].startswith(_spoken(e.kind)) for e in scene.expected)
        ]
        out["false_warnings"] = len(wrong)
        non_safety = sorted(r["t"] for r in said if r["priority"] != "safety")
        gaps = np.diff(non_safety) if len(non_safety) > 1 else np.array([np.inf])
        out["non_safety_min_gap_s"] = float(gaps.min()) if len(gaps) else float("inf")
        out["objects_said_while_walking"] = sum(
            r["kind"] == "object" and r["motion"] == "walking" for r in said
        )
    else:
        objects = [r for r in said if r["kind"] == "object"]
        order = [r["text"].split(",")[0] for r in objects]
        expected = [_spoken(e.kind) for e in scene.expected]
        out["order"] = order
        out["nearest_first"] = order[: len(expected)] == expected and all(
            a["distance_m"] <= b["distance_m"] for a, b in zip(objects, objects[1:])
        )
        for e, r in zip(scene.expected, objects):
            spoken = spoken_distance(r["text"])
            truth = np.hypot(e.near_x - scene.start_x, max(0.0, abs(e.y) - 0.2))
            out["checks"].append(
                {
                    "what": e.kind,
                    "announced": True,
                    "direction_ok": f", {e.direction}," in r["text"],
                    "distance_error_m": None if spoken is None else abs(spoken - truth),
                }
            )
    return out


def _spoken(kind: str) -> str:
    """What the English phrase table calls a kind ("overhang" -> "head-height obstacle")."""
    from semnav.guidance import load_phrases

    return load_phrases("en").name(kind)


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--speak", default="espeak", choices=["espeak", "none"])
    parser.add_argument("--repeats", type=int, default=5, help="latency runs per scene")
    parser.add_argument(
        "--out", type=Path, default=ROOT / "benchmarks" / "results" / "guidance_scenes.md"
    )
    args = parser.parse_args()
    from semnav.guidance.speech import EspeakSpeech

    speech = EspeakSpeech() if args.speak == "espeak" else None
    results, latencies = [], []
    for scene in scenes():
        for k in range(args.repeats):
            records = run_scene(scene, speech, threaded=True)
            latencies += [
                r["latency_ms"] + r["waited_ms"]
                for r in records
                if r["priority"] == "safety" and not r["dropped"]
            ]
            if k == 0:
                results.append(score(scene, records))
    lat = np.asarray(latencies)
    lines = [
        "# Guidance on scripted scenes",
        "",
        f"{datetime.date.today().isoformat()}, rendered 640x480 depth at 30 Hz with the true "
        f"poses, speech {args.speak}. Command: `.venv/bin/python benchmarks/guidance_scenes.py`",
        "",
        "| scene | what | announced at (m) | before 1 m | direction | spoken distance error (m) |",
        "|---|---|---|---|---|---|",
    ]
    for r in results:
        for c in r["checks"]:
            at = "standing" if c.get("at_m") is None else f"{c['at_m']:.2f}"
            err = c["distance_error_m"]
            lines.append(
                f"| {r['scene']} | {c['what']} | {at if c['announced'] else 'not announced'} | "
                f"{'yes' if c.get('before_1m', True) else 'NO'} | "
                f"{'right' if c['direction_ok'] else 'WRONG'} | "
                f"{'-' if err is None else f'{err:.2f}'} |"
            )
    lines += [
        "",
        "| scene | false warnings | objects said while walking | min gap between non-safety sentences (s) | order |",
        "|---|---|---|---|---|",
    ]
    for r in results:
        lines.append(
            f"| {r['scene']} | {r.get('false_warnings', '-')} | "
            f"{r.get('objects_said_while_walking', '-')} | "
            f"{r.get('non_safety_min_gap_s', float('inf')):.1f} | "
            f"{'nearest first' if r.get('nearest_first') else r.get('order', '-')} |"
        )
    lines += [
        "",
        f"Latency, frame arrival to the start of a safety sentence's audio ({len(lat)} warnings, "
        f"{args.repeats} runs per scene, guidance on its own thread): median "
        f"{np.median(lat):.1f} ms, p95 {np.percentile(lat, 95):.1f} ms, max {lat.max():.1f} ms.",
        "",
        "Transcripts (first run):",
        "",
    ]
    for r in results:
        lines.append(f"- {r['scene']}: " + " / ".join(f'"{s}"' for s in r["sentences"]))
    text = "\n".join(lines) + "\n"
    args.out.write_text(text)
    print(text)


if __name__ == "__main__":
    main()
