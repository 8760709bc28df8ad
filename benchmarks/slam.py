"""SLAM benchmark: every sequence in ../shared/data (absent ones skipped) and the shipped
sample; writes benchmarks/results/slam.md.

    .venv/bin/python benchmarks/slam.py [--repeat N]
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import tempfile
from pathlib import Path

import semnav
from semnav.config import SystemConfig
from semnav.eval import evaluate_trajectory
from semnav.pipeline import run_sequence

ROOT = Path(__file__).resolve().parents[1]
SEQUENCES = {
    "7scenes-redkitchen": ROOT.parent / "shared" / "data" / "7scenes-redkitchen",
    "tum-fr3-cabinet-kf": ROOT.parent / "shared" / "data" / "tum-fr3-cabinet-kf",
    "sample (redkitchen 0-149)": ROOT / "data" / "sample",
}


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def run_one(name: str, folder: Path, work: Path) -> dict:
    outputs = run_sequence(semnav.open_source(folder), work / name.split()[0], SystemConfig())
    s = outputs.summary
    row = {
        "sequence": name,
        "frames": s["frames"],
        "tracked": s["tracked"],
        "lost": s["lost"] + s["not_initialized"],
        "keyframes": s["keyframes"],
        "points": s["map_points"],
        "track_median": s["timings"]["track_total"]["median_ms"],
        "track_p95": s["timings"]["track_total"]["p95_ms"],
        "orb_median": s["timings"]["orb"]["median_ms"],
        "fps": s["frames_per_second"],
        "rss": s["peak_rss_mb"],
    }
    if outputs.groundtruth is not None and s["tracked"] >= 3:
        m = evaluate_trajectory(outputs.groundtruth, outputs.trajectory)
        row.update(ate_rmse=m.ate_rmse, ate_median=m.ate_median, ate_max=m.ate_max, matched=m.matched_poses)
    return row


def cm(value: float | None) -> str:
    return "–" if value is None else f"{value * 100:.2f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "slam.md")
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for name, folder in SEQUENCES.items():
            if not folder.is_dir():
                print(f"skipping {name}: {folder} absent")
                continue
            print(f"running {name} ...", flush=True)
            rows.append(run_one(name, folder, Path(tmp)))
    lines = [
        "# SLAM benchmark",
        "",
        f"semnav {semnav.__version__}, {datetime.date.today().isoformat()}, "
        f"{cpu_model()}, {os.cpu_count()} cores, Python {platform.python_version()}. "
        "Default config (1000 ORB features, tracking only: no local BA yet). "
        "ATE: SE3-aligned translation RMSE over the tracked frames (evo). Tracking time per "
        "frame includes ORB extraction; frames/s is the whole run, image decoding included.",
        "",
        "| sequence | frames | tracked | lost | ATE RMSE cm | ATE median cm | ATE max cm "
        "| track ms median | track ms p95 | ORB ms median | frames/s | keyframes | map points |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['sequence']} | {r['frames']} | {r['tracked']} | {r['lost']} | {cm(r.get('ate_rmse'))} "
            f"| {cm(r.get('ate_median'))} | {cm(r.get('ate_max'))} | {r['track_median']:.1f} "
            f"| {r['track_p95']:.1f} | {r['orb_median']:.1f} | {r['fps']:.1f} | {r['keyframes']} | {r['points']} |"
        )
    lines += [
        "",
        "Reference (from the issue, same machine and data): ORB-SLAM3 RGB-D, 1000 features, "
        "redkitchen ATE RMSE 4.8 cm, no lost frames, tracking 17.6 ms median / 24.4 ms p95; "
        "on the cabinet keyframes it loses track on most frames.",
        "",
        "Command: `.venv/bin/python benchmarks/slam.py`",
        "",
    ]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
