"""Segmentation inference benchmark: ONNX Runtime on the CPU, 472x472 centre crops of 640x480
frames, for the shipped model and any others given; writes benchmarks/results/seg.md.

    .venv/bin/python benchmarks/seg.py [--model models/enets_camvid.onnx ...] [--threads 2]

Several models are timed in alternating blocks (five rounds, each model a block of frames in
turn) so that the shared machine's speed changes hit them alike and their ratios are
comparable; blocks, not single frames, because ONNX Runtime's worker threads keep spinning for
a while after a run and would slow whichever session runs next.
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
    parser.add_argument("--model", type=Path, action="append")
    parser.add_argument("--threads", type=int, default=2)
    parser.add_argument("--runs", type=int, default=60)
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "results" / "seg.md")
    args = parser.parse_args()
    models = args.model or [ROOT / "models" / "enets_camvid.onnx"]
    segmenters = [OnnxSegmenter(m, threads=args.threads) for m in models]
    frame = np.random.default_rng(0).integers(0, 255, (480, 640, 3), dtype=np.uint8)
    times: list[list[float]] = [[] for _ in models]
    rounds, per_round = 5, max(2, args.runs // 5)
    for _ in range(rounds):
        for k, segmenter in enumerate(segmenters):
            segmenter.segment(frame)  # first call of a block: the other sessions' threads settle
            for _ in range(per_round):
                start = time.perf_counter()
                segmenter.segment(frame)
                times[k].append((time.perf_counter() - start) * 1000)
    lines = [
        "# Segmentation inference benchmark",
        "",
        f"{datetime.date.today().isoformat()}, {platform.processor() or platform.machine()}, "
        f"{os.cpu_count()} cores, ONNX Runtime CPU provider with {args.threads} threads; "
        f"{args.runs} frames per model in alternating blocks; time per 640x480 frame including the "
        "centre crop and the unclassified border.",
        "",
        "| model | input | parameters | GFLOPs | size MB | median ms | p95 ms | min ms | images/s |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for model, segmenter, t in zip(models, segmenters, times, strict=True):
        meta = segmenter.session.get_modelmeta().custom_metadata_map
        w, h = segmenter.input_size
        params = meta.get("semnav.parameters", "?")
        lines.append(
            f"| {model.name} | {w}x{h} | {params} | {meta.get('semnav.gflops', '?')} | "
            f"{model.stat().st_size / 1e6:.1f} | {np.median(t):.1f} | {np.percentile(t, 95):.1f} | {np.min(t):.1f} | "
            f"{1000 / np.median(t):.1f} |"
        )
    lines += [
        "",
        "Command: `.venv/bin/python benchmarks/seg.py "
        + " ".join(
            f"--model {m.relative_to(ROOT) if m.is_relative_to(ROOT) else m}" for m in models
        )
        + "`",
        "",
    ]
    args.out.write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
