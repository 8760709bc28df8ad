"""SLAM benchmark: every sequence in ../shared/data (absent ones skipped) and the shipped
sample, each run in its own process through the CLI; writes benchmarks/results/slam.md.

    .venv/bin/python benchmarks/slam.py
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT.parent / "shared" / "data"
CALIBRATED = "7scenes"  # the configs/cameras preset, with the folder's own depth units
RUNS = [  # (label, folder, extra config, extra CLI arguments, camera preset or None = folder's)
    ("7scenes-redkitchen", DATA / "7scenes-redkitchen", {}, [], CALIBRATED),
    (
        "7scenes-redkitchen, fed at 30 Hz",
        DATA / "7scenes-redkitchen",
        {},
        ["--realtime"],
        CALIBRATED,
    ),
    (
        "7scenes-redkitchen, deterministic",
        DATA / "7scenes-redkitchen",
        {"deterministic": True},
        [],
        CALIBRATED,
    ),
    (
        "7scenes-redkitchen, tracking only",
        DATA / "7scenes-redkitchen",
        {"local_mapping": False},
        [],
        CALIBRATED,
    ),
    (
        "7scenes-redkitchen, dataset's camera.yaml (fx 585, depth unregistered)",
        DATA / "7scenes-redkitchen",
        {},
        [],
        None,
    ),
    ("tum-fr3-cabinet-kf", DATA / "tum-fr3-cabinet-kf", {}, [], None),
    ("sample (redkitchen 0-149)", ROOT / "data" / "sample", {}, [], None),
]


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def load_note() -> str:
    """A warning for a result table when other jobs shared the machine (1-minute load average
    above one per core while the benchmark ran): its timings then measure the contention."""
    import os

    load, cores = os.getloadavg()[0], os.cpu_count() or 1
    if load <= cores * 1.0:
        return ""
    return (
        f" Load average {load:.1f} on {cores} cores when it finished (other jobs were running): "
        "its times are not representative of this machine."
    )


def camera_file(folder: Path, preset: str, work: Path) -> Path:
    """The named preset with the folder's depth encoding (its camera.yaml's depth_scale and
    invalid_depth), for data converted to other depth units than the preset's raw format."""
    import yaml

    camera = yaml.safe_load((ROOT / "configs" / "cameras" / f"{preset}.yaml").read_text())
    own = yaml.safe_load((folder / "camera.yaml").read_text())
    for key in ("depth_scale", "invalid_depth"):
        camera.pop(key, None)
        if key in own:
            camera[key] = own[key]
    path = work / "camera.yaml"
    path.write_text(yaml.safe_dump(camera))
    return path


def run_one(
    folder: Path, extra: dict, arguments: list[str], camera: str | None, work: Path
) -> tuple[dict, Path]:
    import yaml

    config = work / "config.yaml"
    config.write_text(yaml.safe_dump(extra))
    out = work / "out"
    cli = [
        sys.executable,
        "-m",
        "semnav.cli",
        "run",
        str(folder),
        "--out",
        str(out),
        "--config",
        str(config),
        "--overwrite",
    ]
    if camera is not None:
        cli += ["--camera", str(camera_file(folder, camera, work))]
    cli += arguments
    subprocess.run(cli, check=True, capture_output=True, text=True)
    return json.loads((out / "report.json").read_text()), out / "trajectory.txt"


def ms(report: dict, stage: str, key: str) -> str:
    t = report["timings"].get(stage)
    return "–" if t is None else f"{t[key]:.1f}"


def frames_ms(values: list[float]) -> str:
    """'N, median / p95 / max' of per-frame times in ms, or '-' for none."""
    if not values:
        return "-"
    p50, p95 = np.percentile(values, [50, 95])
    return f"{len(values)}, {p50:.1f} / {p95:.1f} / {max(values):.1f}"


def cm(report: dict, key: str) -> str:
    e = report.get("evaluation")
    return "–" if e is None else f"{e[key] * 100:.2f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "slam.md")
    parser.add_argument(
        "--keep", type=Path, help="copy each run's trajectory.txt here (one file per run)"
    )
    args = parser.parse_args()
    reports = []
    for n, (label, folder, extra, arguments, camera) in enumerate(RUNS):
        if not folder.is_dir():
            print(f"skipping {label}: {folder} absent")
            continue
        print(f"running {label} ...", flush=True)
        with tempfile.TemporaryDirectory() as tmp:
            report, trajectory = run_one(folder, extra, arguments, camera, Path(tmp))
            reports.append((label, report))
            if args.keep:
                args.keep.mkdir(parents=True, exist_ok=True)
                shutil.copy(trajectory, args.keep / f"run{n}.txt")
    from semnav import __version__

    lines = [
        "# SLAM benchmark",
        "",
        f"semnav {__version__}, {datetime.date.today().isoformat()}, {cpu_model()}, "
        f"{os.cpu_count()} cores, Python {platform.python_version()}. Default config (1000 ORB "
        "features, local mapping on its own thread), frames fed as fast as they decode unless said "
        'otherwise ("fed at 30 Hz": at their timestamps, as from a live camera; '
        '"deterministic": mapping inline after each keyframe, single-threaded). ATE: '
        "SE3-aligned translation RMSE over the tracked frames (evo) against the sequence's "
        "ground truth. 7-Scenes runs use the `7scenes` camera preset (colour focal 525.505, "
        "depth resampled from its own 585 camera) unless said otherwise. Tracking time per frame "
        "includes ORB extraction; frames/s is the whole run, image decoding included.",
        "",
        "| sequence | frames | tracked | lost | ATE RMSE cm | ATE median cm | ATE max cm "
        "| track ms median | track ms p95 | frames/s |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for label, r in reports:
        lines.append(
            f"| {label} | {r['frames']} | {r['tracked']} | {r['lost'] + r['not_initialized']} "
            f"| {cm(r, 'ate_rmse')} | {cm(r, 'ate_median')} | {cm(r, 'ate_max')} "
            f"| {ms(r, 'track_total', 'median_ms')} | {ms(r, 'track_total', 'p95_ms')} "
            f"| {r['frames_per_second']:.1f} |"
        )
    lines += [
        "",
        "Mapping:",
        "",
        "| sequence | keyframes created / culled / left | points created / culled / fused / left "
        "| local BA ms median / p95 | mapper queue max | peak RSS MB |",
        "|---|---|---|---|---|---|",
    ]
    for label, r in reports:
        lines.append(
            f"| {label} | {r['keyframes_created']} / {r['keyframes_culled']} / {r['keyframes']} "
            f"| {r['points_created']} / {r['points_culled']} / {r['points_fused']} / {r['map_points']} "
            f"| {ms(r, 'local_ba', 'median_ms')} / {ms(r, 'local_ba', 'p95_ms')} "
            f"| {r['max_mapper_queue']} | {r['peak_rss_mb']:.0f} |"
        )
    lines += [
        "",
        "Reference (from the issues, same machine and data): ORB-SLAM3 RGB-D, 1000 features: "
        "redkitchen ATE RMSE 4.8 cm, no lost frames, tracking 17.6 ms median / 24.4 ms p95; "
        "it loses track on most cabinet frames.",
        "",
        "Command: `.venv/bin/python benchmarks/slam.py`",
        "",
    ]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
