"""Segmentation inference benchmark: ONNX Runtime on the CPU, 472x472 centre crops of 640x480
frames, for the shipped model(s); writes benchmarks/results/seg.md.

    .venv/bin/python benchmarks/seg.py [--model models/enets_camvid.onnx] [--threads 2]
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    from semnav.segmentation.segmenter import OnnxSegmenter

    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--model", type=Path, default=ROOT / "models" / "enets_camvid.onnx")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--runs", type=int, default=30)
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "seg.md")
    args = parser.parse_args()
    segmenter = OnnxSegmenter(args.model, threads=args.threads)
    frame = np.random.default_rng(0).integers(0, 255, (480, 640, 3), dtype=np.uint8)
    for _ in range(3):
        segmenter.segment(frame)
    times = []
    for _ in range(args.runs):
        start = time.perf_counter()
        segmenter.segment(frame)
        times.append((time.perf_counter() - start) * 1000)
    t = np.array(times)
    w, h = segmenter.input_size
    lines = [
        "# Segmentation inference benchmark",
        "",
        f"{datetime.date.today().isoformat()}, {platform.processor() or platform.machine()}, "
        f"{os.cpu_count()} cores, ONNX Runtime CPU provider with {args.threads} threads; "
        f"model `{args.model.name}` ({args.model.stat().st_size / 1e6:.1f} MB) at {w}x{h}, the centre "
        "crop of a 640x480 frame (cropping and the unclassified border included).",
        "",
        "| model | input | median ms | p95 ms | images/s |",
        "|---|---|---|---|---|",
        f"| {args.model.name} | {w}x{h} | {np.median(t):.1f} | {np.percentile(t, 95):.1f} | {1000 / np.median(t):.1f} |",
        "",
        "Command: `.venv/bin/python benchmarks/seg.py`",
        "",
    ]
    args.out.write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
