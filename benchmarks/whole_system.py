"""The whole system at a live camera's pace: 7-Scenes redkitchen (1000 frames) fed at 30 Hz
(`semnav run --realtime`), segmentation, label fusion, the live navigation map, the octree and
guidance as `semnav run` does them by default, against the same with the navigation map built
only at the end and with segmentation off. Runs alternate between the variants, so each
round's rows share the machine's state. Writes benchmarks/results/whole_system.md.

    .venv/bin/python benchmarks/whole_system.py [--rounds 2] [--frames 1000]
"""

from __future__ import annotations

import argparse
import datetime
import os
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from slam import CALIBRATED, DATA, ROOT, cpu_model, run_one  # noqa: E402

VARIANTS = [  # (label, extra config, extra CLI arguments)
    ("default: segmentation, live navigation map", {}, []),
    ("navigation map at the end only", {"semantics": {"navigation_rebuild_s": 0.0}}, []),
    ("segmentation off (live navigation map)", {}, ["--no-segment"]),
]


def cell(section: dict | None, key: str, scale: float = 1.0, digits: int = 1) -> str:
    if not section or section.get(key) is None:
        return "–"
    return f"{section[key] * scale:.{digits}f}"


def row(label: str, r: dict) -> str:
    t, sem, nav = r["timings"], r.get("semantics", {}), r.get("navigation", {})
    live = nav.get("live") or {}
    fusion = t.get("label_fusion")
    labelled = (
        f"{sem['keyframes_labelled']} / {sem['keyframes_dropped']}" if sem.get("enabled") else "–"
    )
    lag = f"{cell(sem.get('lag'), 'median_ms', digits=0)} / {cell(sem.get('lag'), 'p95_ms', digits=0)}"
    updates = (
        f"{live['updates']}: {cell(live.get('update_ms'), 'median_ms', digits=0)} / "
        f"{cell(live.get('update_ms'), 'p95_ms', digits=0)}"
        if live.get("enabled")
        else "off"
    )
    reintegrated = (
        f"{live['integrated']} / {live['reintegrated']} / {live['rebuilds']}"
        if live.get("enabled")
        else "–"
    )
    octree = nav.get("octree", {}).get("insert_ms_per_cloud")
    return (
        f"| {label} | {r['tracked']} / {r['frames']} | {r['frames_per_second']:.1f} "
        f"| {t['track_total']['median_ms']:.1f} / {t['track_total']['p95_ms']:.1f} "
        f"| {labelled} | {lag} | {cell(sem.get('segment'), 'median_ms', digits=0)} "
        f"| {cell(fusion, 'median_ms', digits=2)} / {cell(fusion, 'p95_ms', digits=2)} "
        f"| {updates} | {reintegrated} | {cell(octree, 'median_ms')} "
        f"| {cell(nav, 'time_s')} | {r['peak_rss_mb']:.0f} |"
    )


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--frames", type=int, default=1000)
    parser.add_argument(
        "--out", type=Path, default=ROOT / "benchmarks" / "results" / "whole_system.md"
    )
    args = parser.parse_args()
    folder = DATA / "7scenes-redkitchen"
    if not folder.is_dir():
        sys.exit(f"{folder} absent: this benchmark needs the shared redkitchen recording")
    rows = []
    for round_ in range(1, args.rounds + 1):
        for label, extra, arguments in VARIANTS:
            print(f"round {round_}: {label} ...", flush=True)
            with tempfile.TemporaryDirectory() as tmp:
                cli = ["--realtime", "--max-frames", str(args.frames), *arguments]
                report, _ = run_one(folder, extra, cli, CALIBRATED, Path(tmp))
            rows.append(row(f"{label}, round {round_}", report))
            print(rows[-1], flush=True)
    lines = [
        "# The whole system at 30 Hz",
        "",
        f"{datetime.date.today().isoformat()}, {cpu_model()}, {os.cpu_count()} cores. "
        f"7-Scenes redkitchen, {args.frames} frames fed at their timestamps (30 Hz), `7scenes` "
        "camera preset, default config otherwise (segmentation with the shipped model on one "
        "thread, guidance on, speech to guidance.wav). Command: "
        "`.venv/bin/python benchmarks/whole_system.py`",
        "",
        "| run | tracked | frames/s | tracking ms median / p95 | keyframes labelled / dropped "
        "| lag keyframe -> labels ms median / p95 | segmentation ms median "
        "| fusion ms median / p95 | live map updates: ms median / p95 "
        "| keyframes integrated / re-integrated / floor rebuilds | octree ms per keyframe "
        "| final navigation s | peak RSS MB |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
        *rows,
        "",
        "A live update integrates the keyframes that are new, takes back and re-integrates those "
        "that bundle adjustment or a loop closure moved by more than 2 cm or 1°, and finds the "
        "objects; the floor is refined (least squares on its inliers) every 10 keyframes and the "
        "map rebuilt only when that moves it by more than 1° or 2 cm (the first rebuild is the "
        "first floor found). The final navigation map and octree are built from all keyframes at "
        "their final poses after the run. frames/s is the feed's rate: 1000 frames at 30 Hz "
        "take 33.3 s, plus start-up.",
        "",
    ]
    args.out.write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
