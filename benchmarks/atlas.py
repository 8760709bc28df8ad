"""Never lost for good: sequences built from ../shared/data that make tracking fail (a blackout,
a jump to an unseen part of the room, sparse frames, a return to the start) run with place
recognition (the shipped vocabulary) and without it (`places.vocabulary: none`, the previous
behaviour: relocalisation against the 8 most recent keyframes only, no new maps).
Writes benchmarks/results/atlas.md.

    .venv/bin/python benchmarks/atlas.py [--cases jump,blackout]
"""

from __future__ import annotations

import argparse
import datetime
import platform
import sys
import tempfile
import time
from collections.abc import Iterator
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data"
KITCHEN = DATA / "7scenes-redkitchen"
CABINET = DATA / "tum-fr3-cabinet-kf"
sys.path.insert(0, str(ROOT / "benchmarks"))

from slam import camera_file, cpu_model, frames_ms, load_note  # noqa: E402

from semnav.config import SystemConfig, resolve_camera  # noqa: E402
from semnav.eval import evaluate_trajectory  # noqa: E402
from semnav.eval.trajectory import parse_tum, pose_of_row, read_text  # noqa: E402
from semnav.sources import open_source  # noqa: E402
from semnav.sources.frame import RGBDFrame  # noqa: E402
from semnav.system import System  # noqa: E402


@dataclass
class Case:
    name: str
    folder: Path
    indices: list[int]  # source frames, in the order fed
    blackout: range = range(0)  # positions (in `indices`) fed as black colour, zero depth
    dark: range = range(0)  # positions fed as black colour with their depth (lights off)
    jump_at: int | None = None  # position where the view jumps (or comes back)
    restamp: bool = False  # timestamps continue at 30 Hz instead of the source's own
    preset: str | None = "7scenes"
    note: str = ""
    tracking: dict[str, Any] = field(default_factory=dict)  # tracking settings changed
    references: list[str] = field(default_factory=lambda: ["groundtruth.txt"])


def cases() -> dict[str, Case]:
    kitchen = list(range(1000))
    both = ["groundtruth.txt", "groundtruth_sfm.txt"]
    revisit = list(range(200)) + list(range(350, 550)) + list(range(150))
    return {
        "full": Case("redkitchen, all 1000 frames", KITCHEN, kitchen, references=both),
        "blackout": Case(
            "blackout: frames 380-579 black, no depth",
            KITCHEN,
            kitchen,
            blackout=range(380, 580),
            jump_at=580,
            references=both,
        ),
        "dark": Case(
            "lights off: frames 380-579 black, depth kept",
            KITCHEN,
            kitchen,
            dark=range(380, 580),
            jump_at=380,
            note="an active depth camera sees in the dark; colour is black",
            references=both,
        ),
        "dark-off": Case(
            "lights off, tracking by depth off (as before)",
            KITCHEN,
            kitchen,
            dark=range(380, 580),
            jump_at=380,
            tracking={"depth_tracking_max_s": 0.0},
            references=both,
        ),
        "jump": Case(
            "jump: frames 0-199 then 800-999",
            KITCHEN,
            list(range(200)) + list(range(800, 1000)),
            jump_at=200,
            note="the source's timestamps: 20 s pass at the jump",
            references=both,
        ),
        "revisit": Case(
            "revisit: frames 0-199, 350-549, then 0-149 again",
            KITCHEN,
            revisit,
            jump_at=400,
            restamp=True,
            note="timestamps continued at 30 Hz; 350-549 never see what 0-199 saw",
            references=both,
        ),
        "revisit-merge": Case(
            "revisit, relocalisation off: new maps are forced, merged by place recognition",
            KITCHEN,
            revisit,
            jump_at=400,
            restamp=True,
            tracking={"relocalization_candidates": 0, "relocalization_keyframes": 1},
            references=both,
        ),
        "every5": Case("redkitchen every 5th frame (6 Hz)", KITCHEN, kitchen[::5], references=both),
        "every10": Case(
            "redkitchen every 10th frame (3 Hz)", KITCHEN, kitchen[::10], references=both
        ),
        "cabinet": Case("TUM cabinet keyframes (~1.5 Hz)", CABINET, list(range(58)), preset=None),
        "return": Case(
            "return: all 1000 frames, then 0-149 again",
            KITCHEN,
            kitchen + list(range(150)),
            jump_at=1000,
            restamp=True,
            note="timestamps continued at 30 Hz; the return is tracked on against the first keyframes, so there is no drift left for loop closing to close",
            references=both,
        ),
    }


def feed(case: Case, source: Any) -> Iterator[tuple[int, RGBDFrame, float]]:
    """(position, frame as fed, the source frame's own timestamp)."""
    first = source.read(case.indices[0])
    for position, index in enumerate(case.indices):
        frame = source.read(index)
        if not isinstance(frame, RGBDFrame):
            raise RuntimeError(f"{case.folder}: frame {index} does not read: {frame}")
        own = frame.timestamp
        if case.restamp:
            frame = replace(frame, timestamp=first.timestamp + position / 30.0)
        if position in case.blackout:
            frame = replace(frame, rgb=np.zeros_like(frame.rgb), depth=np.zeros_like(frame.depth))
        if position in case.dark:
            frame = replace(frame, rgb=np.zeros_like(frame.rgb))
        yield position, frame, own


def reference_rows(path: Path) -> dict[float, np.ndarray]:
    """The rows (timestamp tx ty tz qx qy qz qw) of a TUM-format reference by timestamp
    (rounded to 0.1 ms), read and checked by semnav's trajectory reader."""
    return {round(float(row[0]), 4): row for row in parse_tum(read_text(path), path)}


def restamped_reference(reference: Path, own: dict[float, float], out: Path) -> Path:
    """The reference's poses under the fed timestamps (a frame fed twice appears twice)."""
    rows = reference_rows(reference)
    with out.open("w") as f:
        for fed, stamp in sorted(own.items()):
            row = rows.get(round(stamp, 4))
            if row is not None:
                f.write(f"{fed:.6f} " + " ".join(f"{v:.10g}" for v in row[1:]) + "\n")
    return out


def run_case(case: Case, vocabulary: str, work: Path) -> dict[str, Any]:
    camera = (
        camera_file(case.folder, case.preset, work) if case.preset else case.folder / "camera.yaml"
    )
    source = open_source(case.folder, camera)
    config = SystemConfig()
    config.places.vocabulary = vocabulary
    config.semantics.segment = False
    for key, value in case.tracking.items():
        setattr(config.tracking, key, value)
    system = System(resolve_camera(camera), config)
    states: list[str] = []
    maps: list[int] = []
    stamps: list[float] = []
    own: dict[float, float] = {}  # fed timestamp -> the source frame's own
    online: dict[int, np.ndarray] = {}  # position -> T_w_c as tracking reported it
    for position, frame, stamp in feed(case, source):
        result = system.track(frame)
        states.append(result.state)
        maps.append(result.map_id)
        stamps.append(frame.timestamp)
        own[frame.timestamp] = stamp
        if result.state == "ok":
            online[position] = np.array(result.T_w_c)
    start = time.perf_counter()
    system.finish()
    finish_s = time.perf_counter() - start
    stats = system.stats()
    atlas_maps = system.maps()
    out: dict[str, Any] = {
        "frames": len(states),
        "posed_any_map": sum(s == "ok" for s in states),
        "lost": sum(s != "ok" for s in states),
        "maps_created": stats["maps_created"],
        "maps_merged": stats["maps_merged"],
        "loops_closed": stats["loops_closed"],
        "relocalisations": stats["relocalisations"],
        "tracked_by_depth": stats["tracked_by_depth"],
        "maps_left": len([m for m in atlas_maps if m["frames"]]),
        "finish_s": finish_s,
        "track_ms": stats["timings_ms"].get("track_total", []),
        "depth_ms": stats["timings_ms"].get("track_depth", []),
        # frames tracked while a merge or a loop correction ran on the mapping thread
        "during_ms": stats["timings_ms"].get("track_during_correction", []),
        "merge_ms": {
            k: v
            for k, v in stats["timings_ms"].items()
            if (k.startswith("merge_") or k.startswith("loop_")) and v
        },
    }
    # trajectory.txt holds the main map's frames.
    estimate = work / "trajectory.txt"
    system.save_trajectory(estimate)
    out["main_map_frames"] = len(system.trajectory()[0])
    for reference in case.references:
        try:
            truth = restamped_reference(case.folder / reference, own, work / f"ref_{reference}")
            metrics = evaluate_trajectory(truth, estimate)
            out[f"ate_{reference}"] = metrics.ate_rmse
            out[f"ate_max_{reference}"] = metrics.ate_max
        except Exception as error:  # noqa: BLE001 - reported in the table
            out[f"ate_{reference}"] = None
            out[f"error_{reference}"] = str(error)
    # Where the state or the map changed (position, state, map): what a failed check needs
    # to say how the run went.
    out["transitions"] = [
        (p, states[p], maps[p])
        for p in range(len(states))
        if p == 0 or (states[p], maps[p]) != (states[p - 1], maps[p - 1])
    ]
    out["repeat_gaps"] = repeat_gaps(case, online, maps)
    out["seam"] = {
        reference: seam_error(case, online, maps, [own[t] for t in stamps], case.folder / reference)
        for reference in case.references
    }
    if case.jump_at is not None:
        after = states[case.jump_at :]
        first = next((k for k, s in enumerate(after) if s == "ok"), None)
        out["frames_to_pose_after"] = first
        out["lost_after_first_pose"] = (
            sum(s != "ok" for s in after[first:]) if first is not None else None
        )
        out["map_after"] = maps[case.jump_at + first] if first is not None else None
    return out


def repeat_gaps(
    case: Case, online: dict[int, np.ndarray], maps: list[int]
) -> list[tuple[float, float]]:
    """For each source frame fed twice and posed both times in the same map: how far apart
    tracking put the two (cm, degrees), each pose as tracking reported it then. Coming back
    to where it was, this is the drift a loop closure would have to correct."""
    first: dict[int, int] = {}
    gaps = []
    for position, index in enumerate(case.indices):
        if index not in first:
            first[index] = position
            continue
        a, b = first[index], position
        if a in online and b in online and maps[a] == maps[b]:
            rotation = online[a][:3, :3].T @ online[b][:3, :3]
            angle = np.degrees(np.arccos(np.clip((np.trace(rotation) - 1) / 2, -1, 1)))
            gaps.append((100 * float(np.linalg.norm(online[a][:3, 3] - online[b][:3, 3])), angle))
    return gaps


def reference_poses(path: Path) -> dict[float, np.ndarray]:
    """T_w_c of each timestamp (rounded to 0.1 ms) of a TUM-format trajectory."""
    return {stamp: pose_of_row(row) for stamp, row in reference_rows(path).items()}


def seam_error(
    case: Case,
    online: dict[int, np.ndarray],
    maps: list[int],
    source_stamps: list[float],
    reference: Path,
) -> tuple[float, float] | None:
    """Where the source jumps (the return to frame 0 after frame 999): the camera's motion
    from the last frame before to the first after, as tracking estimated it at the time,
    against the reference's (cm, degrees). Tracking locks onto the first frames' map on
    return, so this is the drift the walk had gathered by then, the error a loop closure
    would correct. None where there is no jump in the source or a side was not posed."""
    j = case.jump_at
    if j is None or case.indices[j] == case.indices[j - 1] + 1:
        return None
    if j - 1 not in online or j not in online or maps[j - 1] != maps[j]:
        return None
    truth = reference_poses(reference)
    a, b = truth.get(round(source_stamps[j - 1], 4)), truth.get(round(source_stamps[j], 4))
    if a is None or b is None:
        return None
    estimated = np.linalg.inv(online[j - 1]) @ online[j]
    error = np.linalg.inv(np.linalg.inv(a) @ b) @ estimated
    angle = np.degrees(np.arccos(np.clip((np.trace(error[:3, :3]) - 1) / 2, -1, 1)))
    return 100 * float(np.linalg.norm(error[:3, 3])), float(angle)


def stat(values: list[float], q: float) -> float:
    return float(np.percentile(values, q)) if values else float("nan")


def cm(value: float | None) -> str:
    return "-" if value is None else f"{100 * value:.2f}"


def write_table(
    results: list[tuple[Case, str, dict[str, Any]]], path: Path, seconds: float
) -> None:
    lines = [
        "# Never lost for good: blackout, jump, sparse frames, return (benchmarks/atlas.py)",
        "",
        f"{datetime.date.today()}, {cpu_model()}, Python {platform.python_version()}, "
        f"{seconds:.0f} s.{load_note()} Threaded system (tracking + local mapping with place recognition "
        "on its thread), segmentation off, 7scenes camera preset with the folder's depth units. "
        "`places.vocabulary: none` turns place recognition off: relocalisation tries the 8 most "
        "recent keyframes only (as before this change) and maps are never merged; new maps still "
        "start after 0.5 s and 5 lost frames. ATE: RMSE (and max) in cm after SE3 alignment of "
        "the main map's frames (trajectory.txt) to the dataset's ground truth (gt) and to the SfM "
        "colour reference (sfm).",
        "",
        "| sequence | vocabulary | frames | posed (any map) | lost | main map frames | maps made / merged / left | loops closed | relocalisations | tracked by depth | after the gap: frames to a pose, lost later, map | ATE gt | ATE sfm (max) | track ms median / p95 |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for case, vocabulary, r in results:
        gap = (
            f"{r['frames_to_pose_after']}, {r['lost_after_first_pose']}, map {r['map_after']}"
            if "frames_to_pose_after" in r and r["frames_to_pose_after"] is not None
            else ("never" if "frames_to_pose_after" in r else "-")
        )
        lines.append(
            f"| {case.name} | {vocabulary} | {r['frames']} | {r['posed_any_map']} | {r['lost']} "
            f"| {r['main_map_frames']} ({100 * r['main_map_frames'] / r['frames']:.0f} %) "
            f"| {r['maps_created']} / {r['maps_merged']} / {r['maps_left']} | {r['loops_closed']} | {r['relocalisations']} | {r['tracked_by_depth']} "
            f"| {gap} | {cm(r.get('ate_groundtruth.txt'))} | {cm(r.get('ate_groundtruth_sfm.txt'))} ({cm(r.get('ate_max_groundtruth_sfm.txt'))}) "
            f"| {stat(r['track_ms'], 50):.1f} / {stat(r['track_ms'], 95):.1f} |"
        )
    merges = [(c, v, r) for c, v, r in results if r["merge_ms"]]
    if merges:
        lines += [
            "",
            "Place recognition on the mapping thread, per keyframe (detect) and per merge "
            "(weld: move the map, fuse the seam; ba: bundle adjustment across it) and per loop "
            "(correct: pose graph, points, seam; global BA), ms; and the frames tracked while a "
            "merge or a loop correction ran (the weld and the writing of a corrected pose graph "
            "hold the map lock; the solves share the two cores), ms per frame:",
            "",
            "| sequence | merge detect median / p95 / max | merges: weld, ba | loop detect median / p95 | loops: correct, global BA | tracked meanwhile: frames, ms median / p95 / max |",
            "|---|---|---|---|---|---|",
        ]
        for case, vocabulary, r in merges:
            m = r["merge_ms"]
            d = m.get("merge_detect", [])
            weld = ", ".join(f"{x:.0f}" for x in m.get("merge_weld", [])) or "-"
            ba = ", ".join(f"{x:.0f}" for x in m.get("merge_ba", [])) or "-"
            ld = m.get("loop_detect", [])
            fix = ", ".join(
                f"{a:.0f} + {b:.0f}"
                for a, b in zip(
                    m.get("loop_correct", []), m.get("loop_global_ba", []), strict=False
                )
            )
            lines.append(
                f"| {case.name} | {stat(d, 50):.1f} / {stat(d, 95):.1f} / {max(d, default=0):.1f} "
                f"| {weld}; {ba} | {stat(ld, 50):.1f} / {stat(ld, 95):.1f} | {fix or '-'} | {frames_ms(r['during_ms'])} |"
            )
    depth = [(c, v, r) for c, v, r in results if r["depth_ms"]]
    if depth:
        lines += [
            "",
            "Tracking by depth where features failed, ms per frame tried (building both depth "
            "surfaces and aligning them; median / p95):",
            "",
            "| sequence | vocabulary | frames tried | ms |",
            "|---|---|---|---|",
        ]
        for case, vocabulary, r in depth:
            ms = r["depth_ms"]
            lines.append(
                f"| {case.name} | {vocabulary} | {len(ms)} | {stat(ms, 50):.1f} / {stat(ms, 95):.1f} |"
            )
    repeats = [(c, v, r) for c, v, r in results if len(set(c.indices)) < len(c.indices)]
    if repeats:
        lines += [
            "",
            "Coming back: the images fed twice, where tracking posed each on its second pass "
            "against its first (frames posed in the same map both times; re-tracking "
            "consistency), and the camera's motion across the jump back (the last frame before "
            "to the first after) as tracking estimated it against the reference's (the drift "
            "gathered by then, which tracking's lock onto the first frames' map leaves at the "
            "seam: what a loop closure would correct). Both as tracking reported the poses at "
            "the time, before any final adjustment:",
            "",
            "| sequence | vocabulary | frames compared | cm median / max | degrees median / max | across the jump vs sfm: cm, degrees | vs gt |",
            "|---|---|---|---|---|---|---|",
        ]

        def seam(r: dict[str, Any], reference: str) -> str:
            e = r["seam"].get(reference)
            return "-" if e is None else f"{e[0]:.2f}, {e[1]:.2f}"

        for case, vocabulary, r in repeats:
            cms = [g[0] for g in r["repeat_gaps"]]
            degs = [g[1] for g in r["repeat_gaps"]]
            gaps = (
                f"{stat(cms, 50):.2f} / {max(cms):.2f} | {stat(degs, 50):.2f} / {max(degs):.2f}"
                if cms
                else "- | -"
            )
            lines.append(
                f"| {case.name} | {vocabulary} | {len(cms)} | {gaps} "
                f"| {seam(r, 'groundtruth_sfm.txt')} | {seam(r, 'groundtruth.txt')} |"
            )
    notes = list(dict.fromkeys(f"- {c.name}: {c.note}" for c, _, _ in results if c.note))
    if notes:
        lines += ["", *notes]
    path.write_text("\n".join(lines) + "\n")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--cases", default=",".join(cases()))
    parser.add_argument("--vocabularies", default="shipped,none")
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "atlas.md")
    args = parser.parse_args()
    chosen = [cases()[name] for name in args.cases.split(",")]
    start = time.perf_counter()
    results = []
    for case in chosen:
        if not case.folder.is_dir():
            print(f"skipped {case.name}: {case.folder} absent")
            continue
        for vocabulary in args.vocabularies.split(","):
            with tempfile.TemporaryDirectory() as work:
                r = run_case(case, vocabulary, Path(work))
            results.append((case, vocabulary, r))
            print(
                f"{case.name} [{vocabulary}]: posed {r['posed_any_map']}/{r['frames']}, main "
                f"{r['main_map_frames']}, maps {r['maps_created']}/{r['maps_merged']}, "
                f"ATE gt {cm(r.get('ate_groundtruth.txt'))} sfm {cm(r.get('ate_groundtruth_sfm.txt'))}",
                flush=True,
            )
            write_table(results, args.out, time.perf_counter() - start)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
