"""Frames refined after the final bundle adjustment (`mapping.refine_frames`): each tracked
frame's pose optimised again against the adjusted points it matched, against following its
reference keyframe rigidly (off), and (deterministic and rendered runs only) against refining
frames with as few as 30 inliers (as before `mapping.refine_min_inliers`). Scored on 7-Scenes
redkitchen: deterministic runs (one pair
per sequence, identical until the end of the run, so the difference is the refinement alone) of
all frames, every 2nd from 0 and from 1, every 3rd and every 5th; then threaded runs of all
frames (as semnav runs), on and off alternated round by round. `7scenes` preset with the
folder's depth units, segmentation and guidance off; ATE against the SfM colour reference and
the dataset's ground truth. Then the rendered head turns of benchmarks/head_turns.py (5 and 10
degrees a frame, where loops close), deterministic pairs against their exact ground truth.
Writes benchmarks/results/frame_refinement.md.

    .venv/bin/python benchmarks/frame_refinement.py [--rounds 5]
"""

from __future__ import annotations

import argparse
import datetime
import json
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from depth_noise import SUBSEQUENCES, run, subsequence
from head_turns import EXPOSURE, RATE, head, write_sequence
from head_turns import run as run_turn
from semnav.config import SystemConfig
from slam import CALIBRATED, DATA, ROOT, camera_file, cpu_model, load_note

SEQUENCES = (*SUBSEQUENCES, ("every 5th", 5, 0))
SETTINGS = (("on", ""), ("off", "mapping: {refine_frames: false}\n"))
# Before mapping.refine_min_inliers (80) a frame was refined from tracking's 30 inliers up.
UNGATED = ("on, from 30 inliers", "mapping: {refine_min_inliers: 30}\n")


def run_setting(sequence: Path, folder: Path, extra: str, work: Path, threaded: bool) -> dict:
    work.mkdir()
    result = run(sequence, camera_file(folder, CALIBRATED, work), work, "", extra, threaded)
    report = json.loads((result["out"] / "report.json").read_text())
    refine = report["timings"].get("refine_frames", {}).get("median_ms")
    return {**result, "refined": report["frames_refined"], "refine_ms": refine}


def mean(values: list[float]) -> float:
    return sum(values) / len(values)


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--rounds", type=int, default=5, help="threaded runs of each setting")
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks/results/frame_refinement.md")
    args = parser.parse_args()
    folder = DATA / "7scenes-redkitchen"
    if not folder.is_dir():
        sys.exit(f"{folder} absent")
    start = time.perf_counter()
    paired, threaded = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for name, stride, offset in SEQUENCES:
            sequence = (
                folder if stride == 1 else subsequence(folder, stride, offset, Path(tmp) / name)
            )
            on, off, ungated = (
                run_setting(sequence, folder, extra, Path(tmp) / f"{name}-{k}", False)
                for k, (_, extra) in enumerate((*SETTINGS, UNGATED))
            )
            paired.append((name, on, off, ungated))
            print(name, f"{on['sfm']:.3f} vs {off['sfm']:.3f}, {ungated['sfm']:.3f}", flush=True)
        turns = []
        for step in (5.0, 10.0):
            folder_turn = Path(tmp) / f"turn{step:g}"
            write_sequence(folder_turn, round(540 / step) + 1, 520.0, head(step), RATE, EXPOSURE, 3)
            pair = []
            for refine, min_inliers in ((True, None), (False, None), (True, 30)):
                config = SystemConfig()
                config.deterministic = True
                config.mapping.refine_frames = refine
                if min_inliers is not None:
                    config.mapping.refine_min_inliers = min_inliers
                pair.append(run_turn(folder_turn, step, True, Path(tmp), config=config))
            turns.append((step, *pair))
            print("turn", step, " vs ".join(f"{r['ate_cm']:.3f}" for r in pair), flush=True)
        for k in range(args.rounds):
            for label, extra in SETTINGS:
                r = run_setting(folder, folder, extra, Path(tmp) / f"threaded-{label}-{k}", True)
                threaded.append((label, k, r))
                print(label, k, f"{r['sfm']:.3f}", flush=True)
    lines = [
        "# Frames refined after the final bundle adjustment (benchmarks/frame_refinement.py)",
        "",
        f"{datetime.date.today().isoformat()}, {cpu_model()}, {time.perf_counter() - start:.0f} s."
        + load_note()
        + " `mapping.refine_frames` on (the default) and off; 7-Scenes redkitchen, `7scenes` preset"
        " with the folder's depth units. Command: `.venv/bin/python benchmarks/frame_refinement.py`",
        "",
        (
            "Deterministic runs, one pair per sequence (identical until the run ends); 'from 30':"
            " frames refined from 30 inliers up (before `mapping.refine_min_inliers`, 80):"
        ),
        "",
        (
            "| sequence | frames | refined (from 30) | ATE vs SfM cm, on | off | from 30 "
            "| ATE vs gt cm, on | off | refinement ms |"
        ),
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for name, on, off, ungated in paired:
        lines.append(
            f"| {name} | {on['frames']} | {on['refined']} ({ungated['refined']}) "
            f"| **{on['sfm']:.3f}** | {off['sfm']:.3f} | {ungated['sfm']:.3f} "
            f"| {on['gt']:.2f} | {off['gt']:.2f} | {on['refine_ms']:.0f} |"
        )
    lines.append(
        f"| mean | | | **{mean([p[1]['sfm'] for p in paired]):.3f}** "
        f"| {mean([p[2]['sfm'] for p in paired]):.3f} | {mean([p[3]['sfm'] for p in paired]):.3f} "
        f"| {mean([p[1]['gt'] for p in paired]):.2f} | {mean([p[2]['gt'] for p in paired]):.2f} | |"
    )
    lines += [
        "",
        (
            "Threaded runs of all 1000 frames, alternated round by round (the threads' timing makes"
            " each run differ):"
        ),
        "",
        (
            "| refine_frames | round | tracked | keyframes | ATE vs SfM cm | ATE vs gt cm "
            "| tracking ms median / p95 |"
        ),
        "|---|---|---|---|---|---|---|",
    ]
    for label, k, r in threaded:
        lines.append(
            f"| {label} | {k + 1} | {r['tracked']}/{r['frames']} | {r['keyframes']} "
            f"| {r['sfm']:.3f} | {r['gt']:.2f} | {r['track_ms']:.1f} / {r['track_p95_ms']:.1f} |"
        )
    for label, _ in SETTINGS:
        values = sorted(r["sfm"] for lab, _, r in threaded if lab == label)
        met = sum(v <= 0.65 for v in values)
        lines.append(
            f"| {label}: mean / median | | | | **{mean(values):.3f}** / {values[len(values) // 2]:.3f}"
            f" ({met} of {len(values)} runs <= 0.65) | | |"
        )
    lines += [
        "",
        (
            "Rendered head turns (benchmarks/head_turns.py: 1.5 turns, 30 ms blur, 10 Hz),"
            " deterministic pairs, ATE against the exact ground truth:"
        ),
        "",
        (
            "| degrees per frame | loops closed | ATE cm, on | off | from 30 "
            "| max error cm, on | off | from 30 |"
        ),
        "|---|---|---|---|---|---|---|---|",
    ]
    for step, on, off, ungated in turns:
        lines.append(
            f"| {step:g} | {on['loops']} | **{on['ate_cm']:.3f}** | {off['ate_cm']:.3f} "
            f"| {ungated['ate_cm']:.3f} | {on['max_cm']:.2f} | {off['max_cm']:.2f} "
            f"| {ungated['max_cm']:.2f} |"
        )
    lines.append("")
    args.out.write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
