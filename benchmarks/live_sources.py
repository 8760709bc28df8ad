"""Cameras and recordings without a camera: how faithfully recordings play back, how a live
camera behaves when processing is slower than it, and how fast `semnav serve` stops.

1. The shipped sample (150 frames) as a RealSense .db3 recording written by librealsense's
   software device (depth registered, and depth as its own camera took it, aligned by the
   SDK), and as a `semnav record` folder: each run deterministically, largest pose difference
   from the run on the folder itself.
2. The sample replayed as a live 30 Hz camera while each frame is made slower by 0-80 ms:
   frames dropped, newer frames waiting when the run took one (0 = always the newest), and
   how many frames old the newest pose got.
3. `semnav serve` on the sample replayed live, SIGTERM after 3 s: seconds until it exited with
   its outputs written and the map saved.

Writes benchmarks/results/live_sources.md.

    .venv/bin/python benchmarks/live_sources.py
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
SAMPLE = ROOT / "data" / "sample"


def config(deterministic: bool):
    from semnav.config import SystemConfig

    cfg = SystemConfig(deterministic=deterministic)
    cfg.semantics.segment = False
    cfg.guidance.enabled = False
    return cfg


def positions(folder: Path) -> dict[float, np.ndarray]:
    out = {}
    for line in (folder / "trajectory.txt").read_text().splitlines():
        if line[:1].isdigit():
            v = [float(x) for x in line.split()]
            out[round(v[0], 4)] = np.array(v[1:4])
    return out


def largest_difference(a: Path, b: Path) -> tuple[float, int]:
    pa, pb = positions(a), positions(b)
    common = set(pa) & set(pb)
    return max(float(np.linalg.norm(pa[t] - pb[t])) for t in common), len(common)


class SlowViewer:
    def __init__(self, delay_s: float) -> None:
        self.delay_s = delay_s

    def frame(self, *args, **kwargs) -> None:
        time.sleep(self.delay_s)

    def keyframe_labels(self, *args, **kwargs) -> None:
        pass

    def final(self, **kwargs) -> None:
        pass

    def close(self) -> None:
        pass


def playback(tmp: Path) -> list[str]:
    import semnav
    from semnav.pipeline import run_sequence
    from semnav.sources import open_source
    from semnav.sources.recorder import record

    from tests.unit.realsense_recording import write_recording

    folder = semnav.open_source(SAMPLE)
    n = len(folder)
    reference = run_sequence(folder, tmp / "ref", config(True), evaluate=False).folder
    rows = []
    cases = [
        ("RealSense .db3, depth registered", lambda: open_source(
            write_recording(folder, tmp / "reg.db3", n))),
        ("RealSense .db3, depth as its camera took it, rs.align", lambda: open_source(
            write_recording(folder, tmp / "raw.db3", n, unregistered=True))),
        ("`semnav record` folder", lambda: (record(folder, tmp / "rec"), open_source(tmp / "rec"))[1]),
    ]  # fmt: skip
    for k, (label, make) in enumerate(cases):
        source = make()
        out = run_sequence(source, tmp / f"case{k}", config(True), evaluate=False)
        diff, common = largest_difference(reference, out.folder)
        stream = out.summary.get("source_stream") or {}
        delivered = stream.get("delivered", out.summary["frames"])
        rows.append(
            f"| {label} | {delivered} / {n} | {stream.get('missing', 0)} | {common} "
            f"| {diff * 1000:.3f} |"
        )
        print(rows[-1], flush=True)
    return rows


def live(tmp: Path) -> list[str]:
    import semnav
    from semnav.pipeline import run_sequence
    from semnav.sources import ReplayCamera

    rows = []
    for delay in (0.0, 0.02, 0.04, 0.08):
        camera = ReplayCamera(semnav.open_source(SAMPLE))
        out = run_sequence(
            camera, tmp / f"live{delay}", config(False), evaluate=False, viewer=SlowViewer(delay)
        )
        s, t = out.summary["source_stream"], out.summary["timings"]["track_total"]
        rows.append(
            f"| {delay * 1000:.0f} | {t['median_ms']:.1f} | {s['captured']} | {s['delivered']} "
            f"| {s['dropped']} | {s['max_waiting']} | {s['max_behind']} "
            f"| {out.summary['tracked']} |"
        )
        print(rows[-1], flush=True)
    return rows


def serve_stops(tmp: Path, trials: int) -> list[float]:
    env = {**os.environ, "RERUN_ANALYTICS": "0"}
    took = []
    for k in range(trials):
        out = tmp / f"serve{k}"
        command = [sys.executable, "-m", "semnav.cli", "serve", str(SAMPLE), "--out", str(out),
                   "--speak", "wav"]  # fmt: skip
        process = subprocess.Popen(
            command, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
        )
        time.sleep(3.0)
        process.send_signal(signal.SIGTERM)
        sent = time.monotonic()
        process.wait(timeout=60)
        took.append(time.monotonic() - sent)
        run = next(p for p in out.iterdir() if p.is_dir())
        report = json.loads((run / "report.json").read_text())
        assert process.returncode == 0 and report["interrupted_by"] == "SIGTERM"
        assert (out / "semnav.map").is_file()
        print(f"serve stop {k}: {took[-1]:.2f} s", flush=True)
    return took


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--trials", type=int, default=3)
    parser.add_argument(
        "--out", type=Path, default=ROOT / "benchmarks" / "results" / "live_sources.md"
    )
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        played = playback(Path(tmp))
        slowed = live(Path(tmp))
        stops = serve_stops(Path(tmp), args.trials)
    import pyrealsense2

    lines = [
        "# Cameras and recordings, without a camera",
        "",
        f"{datetime.date.today().isoformat()}, pyrealsense2 {pyrealsense2.__version__}, the shipped "
        "sample (150 frames, 30 Hz). Command: `.venv/bin/python benchmarks/live_sources.py`",
        "",
        "Recordings played back, deterministic runs, against the run on the folder itself:",
        "",
        "| recording | frames delivered | missing | poses compared | largest pose difference mm |",
        "|---|---|---|---|---|",
        *played,
        "",
        "The sample replayed as a live 30 Hz camera (mapping threaded), each frame made slower:",
        "",
        "| extra ms per frame | tracking ms median | captured | run took | dropped "
        "| most newer frames waiting when one was taken | most frames the newest pose was behind "
        "| tracked |",
        "|---|---|---|---|---|---|---|---|",
        *slowed,
        "",
        f"`semnav serve` stopped by SIGTERM after 3 s, {len(stops)} trials: "
        + ", ".join(f"{t:.2f}" for t in stops)
        + " s until exit (outputs written, map saved, exit 0).",
        "",
    ]
    args.out.write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
