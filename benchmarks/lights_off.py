"""Lights off: colour goes black for a while, depth goes on (an active depth camera sees in the
dark). Rendered sequences with exact depth and pose (`synthetic_room` with furniture, the camera
pitched 25 degrees down like a chest-worn one: a walk at 30 Hz, a head turning on the spot at
10 Hz, and a head sweeping left and right for 13 s in the dark) and redkitchen (its own 7-Scenes
depth, against the SfM colour reference), each with tracking by depth on (the default) and off.
Reports the frames posed, those posed by depth alone (and of them those aligned to a keyframe's
depth), and the error of the poses in the dark and in the light after one SE3 alignment of the
whole trajectory. Writes benchmarks/results/lights_off.md.

    .venv/bin/python benchmarks/lights_off.py [--cases walk,turn,sweep,redkitchen]
"""

from __future__ import annotations

import argparse
import datetime
import platform
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

ROOT = Path(__file__).resolve().parents[1]
KITCHEN = ROOT.parent / "shared" / "data" / "7scenes-redkitchen"
sys.path.insert(0, str(ROOT / "benchmarks"))

from head_turns import head  # noqa: E402
from slam import camera_file, cpu_model, load_note  # noqa: E402
from synthetic_room import FURNITURE, default_pose, write_sequence  # noqa: E402

from semnav.config import SystemConfig, resolve_camera  # noqa: E402
from semnav.eval.trajectory import aligned_position_errors  # noqa: E402
from semnav.sources import open_source  # noqa: E402
from semnav.system import System  # noqa: E402


def sweep(s: float) -> tuple[Rotation, np.ndarray]:
    """A wearer standing, looking 20 degrees left and right every 3 s, nodding and swaying a
    little: in the dark, every view is one the keyframes made in the light saw."""
    yaw = np.radians(20) * np.sin(2 * np.pi * s / 3)
    R = Rotation.from_euler("yxz", [yaw, 0.05 * np.sin(1.3 * s), 0.0])
    return R, np.array([0.03 * np.sin(0.7 * s), 0.0, 0.03 * np.cos(0.5 * s)])


@dataclass
class Case:
    name: str
    dark: range  # frames fed with black colour
    frames: int = 0  # rendered cases: how many
    rate: float = 30.0
    step_deg: float = 0.0  # head turn degrees per frame; 0: the walk (or `pose`)
    note: str = ""
    pose: Callable[[float], tuple[Rotation, np.ndarray]] | None = None


CASES = {
    "walk": Case("rendered walk, 30 Hz", range(50, 120), frames=150),
    "turn": Case("rendered head turn, 5 deg a frame at 10 Hz", range(20, 50), 72, 10.0, 5.0),
    "sweep": Case(
        "rendered head sweeping left and right, 10 Hz, 13 s in the dark",
        range(30, 160),
        160,
        10.0,
        note="longer in the dark than tracking.depth_tracking_max_s (10 s), which bounds only "
        "the time away from the keyframes",
        pose=sweep,
    ),
    "redkitchen": Case(
        "redkitchen (vs SfM colour reference)",
        range(380, 580),
        note="7-Scenes' depth turns ~9 % more than its colour images "
        "(seven_scenes_depth_odometry.md): depth alone drifts from a colour reference there",
    ),
}


def looking_down(pose, degrees: float = 25.0):
    """`pose` with the camera pitched down, as a chest-worn camera is: the floor in view."""
    tilt = Rotation.from_euler("x", -np.radians(degrees))

    def tilted(s: float):
        R, t = pose(s)
        return R * tilt, t

    return tilted


def run(case: Case, folder: Path, camera, depth_tracking: bool, work: Path) -> dict:
    source = open_source(folder, camera)
    config = SystemConfig()
    config.semantics.segment = False
    if not depth_tracking:
        config.tracking.depth_tracking_max_s = 0.0
    system = System(resolve_camera(camera) if camera else source.camera, config)
    results, stamps = [], []
    for i, frame in enumerate(source.frames()):
        if i in case.dark:
            frame = replace(frame, rgb=np.zeros_like(frame.rgb))
        results.append(system.track(frame))
        stamps.append(round(frame.timestamp, 4))
    system.finish()
    stats = system.stats()
    system.save_trajectory(work / "estimate.txt")
    reference = folder / (
        "groundtruth_sfm.txt" if case.name.startswith("redkitchen") else "groundtruth.txt"
    )
    times, errors = aligned_position_errors(reference, work / "estimate.txt")
    dark_stamps = {stamps[i] for i in case.dark}
    dark = np.array([round(float(t), 4) in dark_stamps for t in times])
    timings = stats["timings_ms"]
    return {
        "frames": len(results),
        "posed": sum(r.state == "ok" for r in results),
        "dark_posed": sum(results[i].state == "ok" for i in case.dark),
        "by_depth": stats["tracked_by_depth"],
        "on_keyframes": stats["tracked_by_depth_on_keyframes"],
        "relocalisations": stats["relocalisations"],
        "maps": stats["maps_created"],
        "ate_cm": 100 * float(np.sqrt(np.mean(errors**2))),
        "dark_rmse_cm": 100 * float(np.sqrt(np.mean(errors[dark] ** 2))) if dark.any() else None,
        "dark_max_cm": 100 * float(errors[dark].max()) if dark.any() else None,
        "lit_max_cm": 100 * float(errors[~dark].max()),
        "align_ms": median(timings.get("track_depth")),
    }


def median(values: list[float] | None) -> float | None:
    return float(np.median(values)) if values else None


def fmt(value: float | None) -> str:
    return "-" if value is None else f"{value:.2f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--cases", default=",".join(CASES))
    parser.add_argument(
        "--out", type=Path, default=ROOT / "benchmarks" / "results" / "lights_off.md"
    )
    args = parser.parse_args()
    start = time.perf_counter()
    rows = []
    for key in args.cases.split(","):
        case = CASES[key]
        with tempfile.TemporaryDirectory() as tmp:
            work = Path(tmp)
            if key == "redkitchen":
                if not KITCHEN.is_dir():
                    print(f"skipped {case.name}: {KITCHEN} is absent")
                    continue
                folder, camera = KITCHEN, camera_file(KITCHEN, "7scenes", work)
            else:
                folder, camera = work / "seq", None
                pose = looking_down(
                    case.pose or (head(case.step_deg) if case.step_deg else default_pose)
                )
                write_sequence(folder, case.frames, 520.0, pose, case.rate, boxes=FURNITURE)
            for depth_tracking in (True, False):
                r = run(case, folder, camera, depth_tracking, work)
                print(case.name, depth_tracking, r, flush=True)
                rows.append((case, depth_tracking, r))
    lines = [
        "# Lights off: tracking by depth (benchmarks/lights_off.py)",
        "",
        f"{datetime.date.today()}, {cpu_model()}, Python {platform.python_version()}, "
        f"{time.perf_counter() - start:.0f} s.{load_note()} Threaded system, shipped vocabulary, "
        "segmentation off; the dark frames are fed with black colour and their depth. Errors: "
        "position after one SE3 alignment (evo's Umeyama) of every posed frame to the reference (rendered: the "
        "exact pose; redkitchen: the SfM colour reference), split into the dark frames and the lit ones.",
        "",
        "| sequence | tracking by depth | frames (dark) | posed | dark frames posed | by depth (on keyframes) | relocalisations | maps | ATE cm | dark: RMSE / max cm | lit: max cm | ms per frame tracked by depth (median) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for case, on, r in rows:
        lines.append(
            f"| {case.name} | {'on (default)' if on else 'off'} | {r['frames']} ({len(case.dark)}) "
            f"| {r['posed']} | {r['dark_posed']} | {r['by_depth']} ({r['on_keyframes']}) | {r['relocalisations']} | {r['maps']} "
            f"| {r['ate_cm']:.2f} | {fmt(r['dark_rmse_cm'])} / {fmt(r['dark_max_cm'])} | {r['lit_max_cm']:.2f} "
            f"| {fmt(r['align_ms'])} |"
        )
    notes = [f"- {c.name}: {c.note}" for c, on, _ in rows if c.note and on]
    if notes:
        lines += ["", *notes]
    args.out.write_text("\n".join(lines) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
