"""Where a grid cell has no FAST corner at `orb.fast_threshold`, the extractor looks again at
`orb.fast_min_threshold` (ORB-SLAM: 20, then 7). A lower fallback finds corners in weakly
textured cells (white cupboards, a plain cabinet), which gives the pose and the bundle
adjustment constraints spread over more of the image. Measured per fallback value on
7-Scenes redkitchen (four deterministic sequences, as benchmarks/depth_noise.py, and threaded
runs of all 1000 frames, the settings alternated so that load falls on all alike) and on the TUM
cabinet keyframes (textureless, ~1.5 Hz), whose every map is scored against the ground truth:
a pose reported OK must stay trustworthy. Writes benchmarks/results/fast_threshold.md.

    .venv/bin/python benchmarks/fast_threshold.py [--thresholds 7,5,3,2] [--rounds 3]
"""

from __future__ import annotations

import argparse
import datetime
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from depth_noise import SUBSEQUENCES, run, subsequence
from slam import CALIBRATED, DATA, camera_file, cpu_model, load_note

from semnav.eval import evaluate_trajectory

ROOT = Path(__file__).resolve().parents[1]
KITCHEN = DATA / "7scenes-redkitchen"
CABINET = DATA / "tum-fr3-cabinet-kf"


def orb_lines(threshold: int) -> str:
    return f"orb: {{fast_min_threshold: {threshold}}}\n"


def worst_map_error(out: Path, reference: Path) -> tuple[float, int]:
    """Largest frame error (cm) over every map the run left (each aligned on its own) and the
    number of maps with at least 3 frames (fewer cannot be aligned)."""
    worst, maps = 0.0, 0
    for trajectory in sorted(out.glob("trajectory*.txt")):
        lines = [line for line in trajectory.read_text().splitlines() if line.strip()]
        if len([line for line in lines if not line.startswith("#")]) < 3:
            continue
        maps += 1
        worst = max(worst, 100 * evaluate_trajectory(reference, trajectory).ate_max)
    return worst, maps


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--thresholds", default="7,5,3,2")
    parser.add_argument("--rounds", type=int, default=3, help="threaded runs per setting")
    parser.add_argument(
        "--threaded-only",
        action="store_true",
        help="only the threaded runs (a timing table for a quiet machine)",
    )
    parser.add_argument(
        "--out", type=Path, default=ROOT / "benchmarks" / "results" / "fast_threshold.md"
    )
    args = parser.parse_args()
    if not KITCHEN.is_dir():
        sys.exit(f"{KITCHEN} absent")
    thresholds = [int(v) for v in args.thresholds.split(",")]
    start = time.perf_counter()
    deterministic, threaded, cabinet = [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        work_of = iter(Path(tmp) / f"run-{k}" for k in range(10**6))

        def work() -> Path:
            path = next(work_of)
            path.mkdir()
            return path

        camera = camera_file(KITCHEN, CALIBRATED, Path(tmp))
        sequences = [
            KITCHEN if stride == 1 else subsequence(KITCHEN, stride, offset, Path(tmp) / name)
            for name, stride, offset in SUBSEQUENCES
        ]
        for t in [] if args.threaded_only else thresholds:
            results = [run(s, camera, work(), config_extra=orb_lines(t)) for s in sequences]
            sfm = [r["sfm"] for r in results]
            deterministic.append(
                f"| {t} | "
                + " | ".join(f"{v:.3f}" for v in sfm)
                + f" | **{sum(sfm) / len(sfm):.3f}** "
                f"| {sum(r['gt'] for r in results) / len(results):.2f} "
                f"| {sum(r['keyframes'] for r in results)} "
                f"| {'all' if all(r['tracked'] == r['frames'] for r in results) else 'no'} |"
            )
            print(deterministic[-1], flush=True)
        runs: dict[int, list[dict]] = {t: [] for t in thresholds}
        for _ in range(args.rounds):
            for t in thresholds:  # alternated: a load spike falls on every setting alike
                runs[t].append(
                    run(KITCHEN, camera, work(), config_extra=orb_lines(t), threaded=True)
                )
                print(t, f"{runs[t][-1]['sfm']:.3f}", flush=True)
        base = sum(r["track_ms"] for r in runs[thresholds[0]]) / args.rounds
        base_orb = sum(r["orb_ms"] for r in runs[thresholds[0]]) / args.rounds
        for t in thresholds:
            rs = runs[t]
            track = sum(r["track_ms"] for r in rs) / len(rs)
            each = ", ".join(f"{r['sfm']:.3f}" for r in rs)
            orb = sum(r["orb_ms"] for r in rs) / len(rs)
            threaded.append(
                f"| {t} | {each} "
                f"| **{sum(r['sfm'] for r in rs) / len(rs):.3f}** "
                f"| {sum(r['gt'] for r in rs) / len(rs):.2f} "
                f"| {sum(r['keyframes'] for r in rs) / len(rs):.0f} "
                f"| {track:.1f} ({track / base:.2f}x) "
                f"| {sum(r['track_p95_ms'] for r in rs) / len(rs):.1f} "
                f"| {orb:.1f} ({orb / base_orb:.2f}x) |"
            )
        if CABINET.is_dir() and not args.threaded_only:
            for t in thresholds:
                for mode in ("deterministic", "threaded"):
                    r = run(
                        CABINET,
                        CABINET / "camera.yaml",
                        work(),
                        config_extra=orb_lines(t),
                        threaded=mode == "threaded",
                    )
                    worst, maps = worst_map_error(r["out"], CABINET / "groundtruth.txt")
                    cabinet.append(
                        f"| {t} | {mode} | {r['tracked']}/{r['frames']} | {maps} "
                        f"| {r['gt']:.2f} | {worst:.1f} |"
                    )
                    print(cabinet[-1], flush=True)
    names = " | ".join(f"SfM cm, {name}" for name, _, _ in SUBSEQUENCES)
    lines = [
        "# FAST fallback threshold (benchmarks/fast_threshold.py)",
        "",
        f"{datetime.date.today().isoformat()}, {cpu_model()}, {time.perf_counter() - start:.0f} s."
        + load_note()
        + f" Command: `.venv/bin/python {' '.join(['benchmarks/fast_threshold.py', *sys.argv[1:]])}`."
        " `orb.fast_threshold` stays"
        " 20; 7 was the default before this table.",
        "",
    ]
    if deterministic:
        lines += [
            "Redkitchen, deterministic (one result per setting and sequence), ATE against the "
            "SfM colour reference:",
            "",
            f"| fast_min_threshold | {names} | mean SfM cm | mean gt cm | keyframes (4 runs) "
            "| every frame tracked |",
            "|---|---|---|---|---|---|---|---|---|",
            *deterministic,
            "",
        ]
    lines += [
        f"Redkitchen, all 1000 frames, threaded ({args.rounds} runs each, fed as fast as they "
        "decode); tracking time per frame (ORB extraction included) and extraction alone, as "
        "ratios to the first setting's in the same benchmark:",
        "",
        "| fast_min_threshold | SfM cm per run | mean SfM cm | mean gt cm | keyframes "
        "| tracking ms median | tracking ms p95 | ORB extraction ms median |",
        "|---|---|---|---|---|---|---|---|",
        *threaded,
        "",
    ]
    if cabinet:
        lines += [
            "TUM cabinet keyframes (58 frames at ~1.5 Hz, textureless): frames with a pose in "
            "some map, maps of 3 or more frames, ATE of the main map (trajectory.txt) and the "
            "worst frame over all maps, each map aligned on its own, against the ground truth:",
            "",
            "| fast_min_threshold | mode | posed | maps | main map ATE cm | worst frame cm |",
            "|---|---|---|---|---|---|",
            *cabinet,
            "",
        ]
    args.out.write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
